"""The manoeuvres: what the manoeuvre FMU is told, how long to run, which metrics matter.

Definitions follow NOTES.md (fishhook: 75 km/h, handwheel +-270 deg at 720 deg/s, dwell 0.25 s,
hold 3 s, start after 1 s; half-sine bump: left wheels, 20 km/h, 0.08 m high, 1.0 m long, front
wheel on it at 1.0 s).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from fmus.manoeuvre.model import ManoeuvreParams, end_time


@dataclass(frozen=True)
class Metric:
    """A scalar summary of one recorded column: its peak absolute value or its minimum."""

    name: str
    column: str
    kind: str          # "max_abs" | "min"
    unit: str          # SI unit of the value
    display_unit: str  # unit for printing
    display_scale: float = 1.0

    def evaluate(self, values) -> float:
        return float(abs(values).max() if self.kind == "max_abs" else values.min())


DEG = 180.0 / math.pi
FISHHOOK_METRICS = (
    Metric("peak_roll_angle", "vehicle.roll", "max_abs", "rad", "deg", DEG),
    Metric("peak_roll_rate", "vehicle.roll_rate", "max_abs", "rad/s", "deg/s", DEG),
    Metric("peak_roll_accel", "vehicle.roll_accel", "max_abs", "rad/s2", "deg/s2", DEG),
    Metric("peak_lateral_accel", "vehicle.lateral_accel", "max_abs", "m/s2", "m/s2"),
    Metric("min_rcf", "vehicle.rcf", "min", "m2/s2", "m2/s2"),
)
BUMP_METRICS = (
    Metric("peak_bounce", "vehicle.bounce", "max_abs", "m", "mm", 1000.0),
    Metric("peak_bounce_accel", "vehicle.bounce_accel", "max_abs", "m/s2", "m/s2"),
    Metric("peak_roll_angle", "vehicle.roll", "max_abs", "rad", "deg", DEG),
    Metric("peak_roll_accel", "vehicle.roll_accel", "max_abs", "rad/s2", "deg/s2", DEG),
    Metric("peak_pitch_angle", "vehicle.pitch", "max_abs", "rad", "deg", DEG),
    Metric("peak_pitch_accel", "vehicle.pitch_accel", "max_abs", "rad/s2", "deg/s2", DEG),
)


@dataclass(frozen=True)
class Scenario:
    """A manoeuvre ready to run: manoeuvre FMU parameters, vehicle speed, duration, metrics."""

    name: str
    manoeuvre: ManoeuvreParams
    stop_time: float
    metrics: tuple[Metric, ...]

    def manoeuvre_parameters(self) -> dict:
        """Parameter values for the manoeuvre FMU."""
        m = self.manoeuvre
        return {k: getattr(m, k) for k in m.__dataclass_fields__}

    def vehicle_parameters(self) -> dict:
        return {"forward_speed": self.manoeuvre.forward_speed}


def fishhook(speed: float = 75.0 / 3.6, amplitude: float = math.radians(270.0),
             rate: float = math.radians(720.0), dwell: float = 0.25, hold: float = 3.0,
             start: float = 1.0, stop_time: float | None = None) -> Scenario:
    """NHTSA-style fishhook (open loop); runs 1.25 s past the return to straight ahead."""
    m = ManoeuvreParams(scenario="fishhook", forward_speed=speed, start_time=start,
                        handwheel_amplitude=amplitude, steering_rate=rate, dwell=dwell,
                        hold=hold)
    return Scenario("fishhook", m, stop_time if stop_time is not None else end_time(m) + 1.25,
                    FISHHOOK_METRICS)


def bump(speed: float = 20.0 / 3.6, height: float = 0.08, length: float = 1.0,
         side: str = "left", start: float = 1.0, stop_time: float | None = None) -> Scenario:
    """Half-sine bump under one side; runs 2.5 s past the rear wheel leaving the bump."""
    m = ManoeuvreParams(scenario="bump", forward_speed=speed, start_time=start,
                        bump_height=height, bump_length=length, bump_side=side)
    return Scenario("bump", m, stop_time if stop_time is not None else end_time(m) + 2.5,
                    BUMP_METRICS)


def step_steer(speed: float = 75.0 / 3.6, amplitude: float = math.radians(20.0),
               rate: float = math.radians(500.0), start: float = 1.0,
               stop_time: float | None = None) -> Scenario:
    """ISO 7401 step steer: handwheel to a fixed angle as fast as a driver can, then held."""
    m = ManoeuvreParams(scenario="step_steer", forward_speed=speed, start_time=start,
                        handwheel_amplitude=amplitude, steering_rate=rate)
    return Scenario("step_steer", m, stop_time if stop_time is not None else end_time(m) + 4.0,
                    FISHHOOK_METRICS)


SCENARIOS = {"fishhook": fishhook, "bump": bump, "step_steer": step_steer}
