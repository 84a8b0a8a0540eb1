"""HIS hydraulics: nonlinear lumped finite-element fluid network of interconnected struts."""
