"""Linear viscous shock absorbers at the four wheel stations (paper, Table 1: C_si)."""
from __future__ import annotations

from dataclasses import dataclass

WHEELS = ("fl", "fr", "rl", "rr")


@dataclass(frozen=True)
class DamperParams:
    """Damping coefficient per axle [N s/m]; the paper uses 2000 on all four struts."""

    damping_front: float = 2000.0
    damping_rear: float = 2000.0

    def __post_init__(self):
        for name in ("damping_front", "damping_rear"):
            value = getattr(self, name)
            if not (value >= 0.0 and value < 1e6):
                raise ValueError(f"{name} = {value!r} N s/m is outside the allowed range [0, 1e6)")

    def coefficients(self) -> tuple[float, float, float, float]:
        """Damping coefficient of each wheel station, in WHEELS order."""
        return (self.damping_front, self.damping_front, self.damping_rear, self.damping_rear)


def strut_forces(params: DamperParams, velocities) -> list[float]:
    """Strut forces [N] (positive pushes body and wheel apart) for strut compression
    velocities [m/s] (positive in compression): a damper resists the motion."""
    return [c * v for c, v in zip(params.coefficients(), velocities)]
