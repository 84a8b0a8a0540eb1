"""Frequency response of the car to road inputs: the transmissibility of body bounce, roll and
pitch acceleration, from the linearised car and checked by co-simulation.

Inputs (:data:`INPUTS`), per metre of road height under the front-left wheel:

- ``in_phase``: every wheel, the rear ones ``wheelbase / speed`` later (both tracks alike);
- ``anti_phase``: the right wheels opposite to the left ones, the rear ones later (a road that
  rolls the car);
- ``warp``: fl and rr up, fr and rl down, at once (an articulation rig).

The transmissibility of an output is its acceleration over the road's vertical acceleration at
the front-left wheel (for a harmonic input the same as the displacement ratio): bounce [1],
roll and pitch [rad/m]. Linearised (:class:`LinearCar`): the modal analysis's state matrix about
rest (:func:`cosim.modes.linearise`, with the tyres' lag as run) and its road input matrices
(:func:`cosim.modes.road_input`), solved at each frequency. Co-simulated
(:func:`estimate`): a ``random_road`` run whose right track follows the input
(:func:`check_scenario`), long enough for one whole period of the road once the start's
transients have died out. The road is periodic and every line of its spectrum excited, so over
that period the response is periodic too, and the cross-spectrum over the road's spectrum
(scipy.signal.csd / welch, one segment of exactly the period, no window: no leakage) is the
transmissibility at every line, divided by the road's ``(j 2 pi f)^2``. :func:`compare` sets
both side by side at the peaks of the linear curves.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cosim.result import Result
from cosim.ride import metrics as ride
from fmus.manoeuvre.model import last_start, road_period
from fmus.vehicle9dof.model import STATE_INDEX, STEP_MEAN_OUTPUTS

INPUTS = {"in_phase": ((1.0, 1.0, 1.0, 1.0), True), "anti_phase": ((1.0, -1.0, 1.0, -1.0), True),
          "warp": ((1.0, -1.0, -1.0, 1.0), False)}
"""Road input -> (height per wheel per metre at fl, WHEELS order; whether the rear wheels
follow the front ones with the wheelbase delay). The ``road_tracks`` of a random road that
makes it."""
_RATE_OF = {f"vehicle.{name}": rate for name, rate, _ in STEP_MEAN_OUTPUTS}
OUTPUTS = {output: (_RATE_OF[column], column, unit) for output, column, unit in
           (("bounce", ride.BOUNCE, "1"), ("roll", ride.ROLL, "rad/m"),
            ("pitch", ride.PITCH, "rad/m"))}
"""Output -> (its rate state, the recorded acceleration (the ride metrics' step mean), the
transmissibility's unit)."""
PAIRS = (("in_phase", "bounce"), ("in_phase", "pitch"), ("anti_phase", "roll"),
         ("warp", "roll"))
"""The (input, output) pairs that matter: what each input chiefly moves."""
REFERENCE = "manoeuvre.road_z_fl"         # the input's recorded road height
BAND = (0.3, 20.0)                        # Hz: the band the peaks are sought in
PEAK_SHARE = 0.1                          # a peak below this share of the curve's largest
#                                           value in the band is not a mode peak
SETTLE = 5.0                              # s: the start's transients die out (the slowest
#                                           body and lateral modes decay by e^-5 in 1.2 s)


@dataclass(frozen=True)
class LinearCar:
    """The car linearised about rest, straight ahead at ``speed`` [m/s]: ``A`` (kept states
    ``keep`` of the reference car), the road input matrices ``Bz`` (per metre of height) and
    ``Bv`` (per m/s of its rate) and the ``wheelbase`` [m] that delays the rear wheels."""

    suspension: str
    A: np.ndarray
    Bz: np.ndarray
    Bv: np.ndarray
    keep: np.ndarray
    speed: float
    wheelbase: float

    def transmissibility(self, road_input: str, freqs) -> dict[str, np.ndarray]:
        """The complex transmissibility of every :data:`OUTPUTS` entry from ``road_input`` (a
        name of :data:`INPUTS`) at the frequencies ``freqs`` [Hz] (positive)."""
        pattern, delayed = INPUTS[road_input]
        delay = np.array([0.0, 0.0, 1.0, 1.0]) * (self.wheelbase / self.speed if delayed else 0.0)
        rows = {name: int(np.flatnonzero(self.keep == STATE_INDEX[state])[0])
                for name, (state, _, _) in OUTPUTS.items()}
        eye = np.eye(len(self.A))
        out = {name: np.empty(len(freqs), dtype=complex) for name in OUTPUTS}
        for k, f in enumerate(np.asarray(freqs, dtype=float)):
            jw = 2j * math.pi * f
            u = np.array(pattern) * np.exp(-jw * delay)
            x = np.linalg.solve(jw * eye - self.A, (self.Bz + jw * self.Bv) @ u)
            for name, row in rows.items():   # acceleration jw v over the road's (jw)^2
                out[name][k] = x[row] / jw
        return out


def linear_car(suspension: str, vehicle: dict | None = None, tyre: dict | None = None,
               suspension_parameters: dict | None = None) -> LinearCar:
    """The :class:`LinearCar` of ``suspension`` with FMU parameter values ``vehicle``,
    ``tyre`` and ``suspension_parameters`` (the speed is the vehicle's ``forward_speed``), the
    tyres as the co-simulation runs them (a transient tyre's lagged slips are states)."""
    from cosim.modes import _car, linearise, road_input

    car = _car(suspension, vehicle, tyre, suspension_parameters, "tyres", steady=False)
    A, keep = linearise(car)
    Bz, Bv = road_input(car, keep)
    p = car.vehicle.params
    return LinearCar(car.suspension, A, Bz, Bv, keep, p.forward_speed, p.a + p.b)


def peaks(freqs: np.ndarray, gain: np.ndarray) -> list[int]:
    """Indices of the local maxima of ``gain`` over ``freqs`` inside :data:`BAND` that reach
    :data:`PEAK_SHARE` of the largest value there: the mode peaks."""
    inside = (freqs >= BAND[0]) & (freqs <= BAND[1])
    top = gain[inside].max()
    return [k for k in range(1, len(gain) - 1)
            if inside[k] and gain[k] >= gain[k - 1] and gain[k] > gain[k + 1]
            and gain[k] >= PEAK_SHARE * top]


def check_scenario(road_input: str, vehicle: dict | None = None, **options):
    """The ``random_road`` scenario (``options`` as its own, the speed the ``vehicle``'s
    ``forward_speed``) whose tracks make ``road_input``, run for :data:`SETTLE` after the rear
    wheels are on the full road and then one whole period of the road."""
    from cosim.scenarios import SCENARIO_TYPES

    road = SCENARIO_TYPES["random_road"]
    speed = (vehicle or {}).get("forward_speed", road.defaults()["forward_speed"])
    base = road.build(vehicle=vehicle, forward_speed=speed, road_tracks=road_input, **options)
    m = base.manoeuvre
    stop = last_start(m)[0] + SETTLE + road_period(m) / m.forward_speed
    return road.build(vehicle=vehicle, forward_speed=speed, road_tracks=road_input,
                      stop_time=stop, **options)


def estimate(result: Result, scenario, output: str) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies [Hz] (the road's lines) and the co-simulated complex transmissibility of
    ``output`` (a name of :data:`OUTPUTS`) from the ``random_road`` run ``result`` of
    ``scenario`` (:func:`check_scenario`): over its last whole period of the road, resampled
    evenly, csd(road, acceleration) / psd(road) of one unwindowed segment, over
    (j 2 pi f)^2. A ValueError if the run is too short for it."""
    from scipy.signal import csd, welch

    m = scenario.manoeuvre
    period = road_period(m) / m.forward_speed
    begins = result.time[-1] - period
    if begins < last_start(m)[0] + SETTLE - 1e-9:
        raise ValueError(f"{scenario.name}: the run ends at {result.time[-1]:.4g} s, before "
                         f"{SETTLE:g} s on the full road and a whole period ({period:.4g} s) "
                         "of it: make it with check_scenario")
    count = int(round(period / float(np.median(np.diff(result.time)))))
    grid = begins + period * np.arange(count) / count
    road = np.interp(grid, result.time, result[REFERENCE])
    accel = np.interp(grid, result.time, result[OUTPUTS[output][1]])
    spectra = {"fs": count / period, "window": "boxcar", "nperseg": count, "detrend": False}
    f, pxx = welch(road, **spectra)
    _, pxy = csd(road, accel, **spectra)
    lines = pxx > 1e-9 * pxx.max()            # the lines the road excites
    f = f[lines]
    return f, pxy[lines] / pxx[lines] / (2j * math.pi * f) ** 2


@dataclass(frozen=True)
class PeakCheck:
    """A mode peak of one (input, output) pair: its frequency [Hz] on the estimate's grid,
    the linearised and the co-simulated |transmissibility| there, and their relative
    difference (co-simulated over linearised, minus 1)."""

    road_input: str
    output: str
    frequency: float
    linear: float
    cosim: float

    @property
    def difference(self) -> float:
        return self.cosim / self.linear - 1.0


def compare(model: LinearCar, road_input: str, output: str, freqs: np.ndarray,
            estimated: np.ndarray) -> list[PeakCheck]:
    """Each mode peak of the linearised ``output`` from ``road_input`` (:func:`peaks`, on the
    estimate's frequencies ``freqs``) with the co-simulated ``estimated`` transmissibility
    (:func:`estimate`) at the same frequency."""
    linear = np.abs(model.transmissibility(road_input, freqs)[output])
    return [PeakCheck(road_input, output, float(freqs[k]), float(linear[k]),
                      float(abs(estimated[k]))) for k in peaks(freqs, linear)]
