"""Co-simulation of a 9-DOF vehicle with Magic Formula tyres and HIS or conventional dampers."""
