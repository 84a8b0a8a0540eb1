"""Magic Formula tyre (MF 5.2 / 6.1 / 6.2 steady state): .tir reader, physics and FMI adapter."""
