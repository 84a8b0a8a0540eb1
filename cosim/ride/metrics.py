"""Ride metrics of a recorded random-road run (the ``random_road`` scenario's, sweep metrics).

Each is a function ``(result, scenario) -> float`` in SI units, smaller being better, evaluated
over the stretch where the rear wheels are on the full profile (from
:func:`fmus.manoeuvre.model.last_start` to the end). The record is first put on a uniform
time grid (the median sample interval; with error control the samples are not evenly spaced),
and an acceleration is weighted over the whole record, from rest, before the stretch is cut
out (the weighting has memory). Accelerations are the sprung-mass CG's (the 9-DOF car has no
seat), each its mean over the communication step that ends at the sample (the vehicle's
``*_accel_mean`` outputs): vertical with Wk, roll and pitch with We (ISO 2631-1,
:mod:`cosim.ride.iso2631`).

- ``rms_bounce_accel_wk``, ``rms_roll_accel_we``, ``rms_pitch_accel_we``: weighted RMS;
- ``vibration_total``: ``sqrt(a_wz^2 + (0.63 a_wrx)^2 + (0.4 a_wry)^2)`` [m/s^2], the
  standard's comfort factors for the seat surface;
- ``vdv_bounce`` [m/s^1.75] and ``crest_factor_bounce`` of the Wk-weighted bounce;
- ``dynamic_tyre_load``: the largest over the wheels of RMS(Fz - static Fz) / static Fz (road
  holding; 1/3 means that the load reaches zero at about 3 sigma);
- ``rms_strut_travel`` [m]: the largest over the struts of the RMS compression from the static
  position;
- ``stroke_use``: the largest share of the free travel to the bump or rebound stop
  (``bump_stop_clearance``, ``rebound_stop_clearance`` of the vehicle) that a strut uses, at
  its peak (1: it reaches a stop).
"""
from __future__ import annotations

import numpy as np

from cosim.result import Result
from cosim.ride.iso2631 import COMFORT_FACTORS, WE, WK, Weighting, crest_factor, rms, vdv, weighted
from fmus.manoeuvre.model import WHEELS, last_start
from fmus.vehicle9dof.model import STEP_MEAN_NAMES, VehicleParams

BOUNCE, ROLL, PITCH = (f"vehicle.{name}" for name in STEP_MEAN_NAMES)
"""The weighted accelerations: the vehicle's step means, not its instantaneous accelerations at
the communication points, which a stiff suspension's held strut force distorts (docs/ride.md)."""


def uniform(result: Result) -> tuple[float, np.ndarray, Result]:
    """``result`` on a uniform time grid from its first to its last sample, at the median
    sample interval (linear interpolation; a uniform record is unchanged): the interval [s],
    the grid and the resampled result."""
    dt = float(np.median(np.diff(result.time)))
    count = int(round((result.time[-1] - result.time[0]) / dt)) + 1
    grid = result.time[0] + dt * np.arange(count)
    data = np.column_stack([np.interp(grid, result.time, column) for column in result.data.T])
    return dt, grid, Result(grid, list(result.columns), data)


def _stretch(grid: np.ndarray, scenario) -> np.ndarray:
    """The samples of ``grid`` on the evaluated stretch of ``scenario`` (a ValueError if the
    run ends before it)."""
    begins, what = last_start(scenario.manoeuvre)
    inside = grid >= begins - 1e-9
    if inside.sum() < 2:
        raise ValueError(f"{scenario.name}: the run ends before {what} ({begins:.4g} s): no "
                         "ride metric")
    return inside


def weighted_stretch(result: Result, scenario, column: str, weighting: Weighting
                     ) -> tuple[float, np.ndarray]:
    """The sample interval [s] and the ``column`` of ``result`` weighted by ``weighting`` over
    the evaluated stretch of ``scenario``."""
    dt, grid, even = uniform(result)
    return dt, weighted(even[column], dt, weighting)[_stretch(grid, scenario)]


def rms_bounce_accel_wk(result: Result, scenario) -> float:
    """Wk-weighted RMS of the vertical acceleration [m/s^2]."""
    return rms(weighted_stretch(result, scenario, BOUNCE, WK)[1])


def rms_roll_accel_we(result: Result, scenario) -> float:
    """We-weighted RMS of the roll acceleration [rad/s^2]."""
    return rms(weighted_stretch(result, scenario, ROLL, WE)[1])


def rms_pitch_accel_we(result: Result, scenario) -> float:
    """We-weighted RMS of the pitch acceleration [rad/s^2]."""
    return rms(weighted_stretch(result, scenario, PITCH, WE)[1])


def vibration_total(result: Result, scenario) -> float:
    """Vibration total value [m/s^2] of the weighted vertical, roll and pitch accelerations
    with the standard's comfort factors (:data:`COMFORT_FACTORS`)."""
    k = COMFORT_FACTORS
    return float(np.sqrt(rms_bounce_accel_wk(result, scenario) ** 2
                         + (k["rx"] * rms_roll_accel_we(result, scenario)) ** 2
                         + (k["ry"] * rms_pitch_accel_we(result, scenario)) ** 2))


def vdv_bounce(result: Result, scenario) -> float:
    """Vibration dose value of the Wk-weighted vertical acceleration [m/s^1.75]."""
    dt, a = weighted_stretch(result, scenario, BOUNCE, WK)
    return vdv(a, dt)


def crest_factor_bounce(result: Result, scenario) -> float:
    """Crest factor of the Wk-weighted vertical acceleration."""
    return crest_factor(weighted_stretch(result, scenario, BOUNCE, WK)[1])


def dynamic_tyre_load(result: Result, scenario) -> float:
    """The largest RMS(Fz - Fz at rest) / (Fz at rest) of the four tyres (the run starts at
    static equilibrium, so its first sample is the static load)."""
    _, grid, even = uniform(result)
    inside = _stretch(grid, scenario)
    ratios = []
    for w in WHEELS:
        load = even[f"vehicle.Fz_{w}"]
        ratios.append(rms(load[inside] - load[0]) / load[0])
    return max(ratios)


def rms_strut_travel(result: Result, scenario) -> float:
    """The largest RMS strut compression from the static position [m]."""
    _, grid, even = uniform(result)
    inside = _stretch(grid, scenario)
    return max(rms(even[f"vehicle.strut_displacement_{w}"][inside]) for w in WHEELS)


def stroke_use(result: Result, scenario) -> float:
    """The largest share of its free travel to a stop that a strut uses: its peak compression
    over ``bump_stop_clearance``, its peak extension over ``rebound_stop_clearance`` (the
    vehicle's the scenario was built for)."""
    p = VehicleParams(**{k: scenario.vehicle[k] for k in ("bump_stop_clearance",
                                                          "rebound_stop_clearance")
                         if k in scenario.vehicle})
    _, grid, even = uniform(result)
    inside = _stretch(grid, scenario)
    use = 0.0
    for w in WHEELS:
        travel = even[f"vehicle.strut_displacement_{w}"][inside]
        use = max(use, travel.max() / p.bump_stop_clearance,
                  -travel.min() / p.rebound_stop_clearance)
    return float(use)
