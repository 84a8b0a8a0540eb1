"""Nine-DOF full-car handling model (sprung body, four unsprung masses, constant forward speed)."""
