"""Conventional shock absorbers: one linear viscous damper per wheel station."""
