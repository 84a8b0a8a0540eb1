"""Scenario signals (handwheel angle, road heights) as an FMU, so the whole system is FMUs."""
