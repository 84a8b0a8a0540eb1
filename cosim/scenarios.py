"""The manoeuvres: their options (with defaults and units), what the manoeuvre FMU is told, how
long to run, which metrics and figures matter.

Paper scenarios follow NOTES.md (fishhook: 75 km/h, handwheel +-270 deg at 720 deg/s, dwell
0.25 s, hold 3 s, start after 1 s; half-sine bump: left wheels, 20 km/h, 0.08 m high, 1.0 m
long, front wheel on it at 1.0 s). The others are documented in docs/scenarios.md.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import partial

from cosim.master import check_run
from cosim.monitor import MIN_SAMPLES
from cosim.ride import metrics as ride
from cosim.ride.warp import diagonal_load_split, warp_stiffness
from cosim.settings import FIXED_STEP, MasterSettings
from cosim.system import track_width, wheelbase
from fmus.driver.model import TURNS, DriverParams, path_length
from fmus.manoeuvre.model import BUMP_SIDES, ManoeuvreParams, end_time, input_features, last_start
from fmus.manoeuvre.roads import CLASSES, TRACKS
from fmus.vehicle9dof.model import VehicleParams

DEG = 180.0 / math.pi
G = 9.80665          # m/s2: standard gravity, the g of the handling tests' per-g gradients

# Fewest communication steps over a feature of a scenario's input (a steering ramp, a dwell,
# the passage over the bump), by the signal it shapes. Measured at 2 ms against 0.25 ms with
# the feature shortened: the bump (conventional car) keeps every metric within 1.1 % over 20
# steps, 4.6 % over 10, 13 % over 5; a 5 deg steering ramp over 2 to 5 steps stays within the
# HIS car's own 2 % (roll acceleration peaks) and 0.3 % (conventional), over one step the HIS
# car is 24 % off; dwells and holds of one step change nothing. At 2 ms every scenario passes
# with its defaults (the step steer's ramp is 30 steps, the bump 90). A random road's shortest
# wavelength (its period at the speed) over 3.9 steps (3 ms at 30 m/s) keeps the conventional
# car's ride metrics within 0.5 % of 0.5 ms, over 2.9 steps within 1.5 %.
STEPS_PER_FEATURE = {"handwheel": 5, "road": 20, "wavelength": 4}


@dataclass(frozen=True)
class Metric:
    """A scalar summary of a run: the peak absolute value or the minimum of one recorded
    column, or (kind ``"run"``) ``function(result, scenario)``, a quantity of the whole run
    (several columns, the time, the scenario's settings), smaller being better unless
    ``maximise``; its ``column`` is then the one it is mostly about."""

    name: str
    column: str
    kind: str          # "max_abs" | "min" | "run"
    unit: str          # SI unit of the value
    display_unit: str  # unit for printing
    display_scale: float = 1.0
    function: Callable | None = None
    maximise: bool = False   # kind "run": larger is better (a margin)

    def evaluate(self, values) -> float:
        """The metric of the recorded column ``values`` (an array), in its SI ``unit``; a
        ValueError for a metric of the whole run (:meth:`of`)."""
        if self.function is not None:
            raise ValueError(f"{self.name} is a metric of the whole run, not of one column")
        return float(abs(values).max() if self.kind == "max_abs" else values.min())

    def of(self, result, scenario: Scenario) -> float:
        """The metric of ``result``, the recorded run of ``scenario``, in its SI ``unit``."""
        if self.function is not None:
            return float(self.function(result, scenario))
        return self.evaluate(result[self.column])


@dataclass(frozen=True)
class Figure:
    """One time-history plot: a recorded column against time, both suspensions on one axes."""

    number: int        # the paper's figure number (0: not in the paper)
    slug: str          # the PNG file name's end
    column: str
    label: str         # y-axis label with unit
    scale: float = 1.0
    against: str = "time"   # or "distance": travelled since the manoeuvre start


@dataclass(frozen=True)
class Option:
    """A scenario setting: a ManoeuvreParams field, or ``steering_ratio`` (vehicle) or
    ``stop_time``; SI units (``unit``), a default (None: the scenario works it out) and, for a
    text setting, its ``choices``."""

    name: str
    default: float | str | None
    unit: str
    help: str
    choices: tuple[str, ...] = ()

    def check(self, value):
        """``value`` for this option (a number as a float, an integer option's as an int), or
        a one-line ValueError naming the option, the value and what it may be: one of the
        choices, an integer (an option whose default is one), or a finite number."""
        if self.choices:
            if not isinstance(value, str) or value not in self.choices:
                raise ValueError(f"{self.name} = {value!r} must be one of "
                                 f"{', '.join(self.choices)}")
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            raise ValueError(f"{self.name} = {value!r} must be a finite number [{self.unit}]")
        if type(self.default) is int:
            if value != int(value):
                raise ValueError(f"{self.name} = {value!r} must be an integer")
            return int(value)
        return float(value)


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


def _handling(module: str, name: str, *args) -> float:
    """``cosim.handling.<module>.<name>(*args)``, imported when a metric is evaluated (the
    handling modules import this registry)."""
    from importlib import import_module

    return getattr(import_module(f"cosim.handling.{module}"), name)(*args)


# FMVSS 126 (cosim/handling/fmvss126.py, docs/scenarios.md): A of a slowly increasing steer,
# the S5.2 quantities of one sine-with-dwell run (Unjudged where the run does not have them)
_SWD = partial(_handling, "fmvss126", "swd_quantity")
SIS_METRICS = (
    Metric("handwheel_at_0_3g", "manoeuvre.steering_wheel_angle", "run", "rad", "deg", DEG,
           function=partial(_handling, "fmvss126", "sis_angle")),
    Metric("peak_lateral_accel", "vehicle.lateral_accel", "max_abs", "m/s2", "m/s2"),
    Metric("peak_roll_angle", "vehicle.roll", "max_abs", "rad", "deg", DEG),
)
SWD_METRICS = FISHHOOK_METRICS + (
    Metric("yaw_rate_ratio_1s", "vehicle.yaw_rate", "run", "1", "%", 100.0,
           function=partial(_SWD, "yaw_rate_ratio_1")),
    Metric("yaw_rate_ratio_1_75s", "vehicle.yaw_rate", "run", "1", "%", 100.0,
           function=partial(_SWD, "yaw_rate_ratio_175")),
    Metric("lateral_displacement", "vehicle.y_global", "run", "m", "m",
           function=partial(_SWD, "lateral_displacement"), maximise=True),
)

# ISO 4138 at constant radius (cosim/handling/steady_state.py): the steady values over the
# run's last second and the gradients as secants from zero a_y, signed as a left turn
_STEADY = partial(_handling, "steady_state", "steady_metric")
_SECANT = partial(_handling, "steady_state", "secant_metric")
PER_G = "rad.s2/m"        # the SI unit of a gradient per lateral acceleration
STEADY_STATE_METRICS = (
    Metric("lateral_accel", "vehicle.lateral_accel", "run", "m/s2", "m/s2",
           function=partial(_STEADY, "lateral_accel")),
    Metric("steering_wheel_angle", "driver.steering_wheel_angle", "run", "rad", "deg", DEG,
           function=partial(_STEADY, "steering_wheel_angle")),
    Metric("roll_angle", "vehicle.roll", "run", "rad", "deg", DEG,
           function=partial(_STEADY, "roll")),
    Metric("sideslip_angle", "vehicle.lateral_velocity", "run", "rad", "deg", DEG,
           function=partial(_STEADY, "sideslip")),
    Metric("understeer_gradient", "driver.steering_wheel_angle", "run", PER_G, "deg/g",
           DEG * G, function=partial(_SECANT, "understeer")),
    Metric("roll_gradient", "vehicle.roll", "run", PER_G, "deg/g", DEG * G,
           function=partial(_SECANT, "roll")),
    Metric("sideslip_gradient", "vehicle.lateral_velocity", "run", PER_G, "deg/g", DEG * G,
           function=partial(_SECANT, "sideslip")),
    Metric("path_deviation", "driver.path_deviation", "run", "m", "mm", 1000.0,
           function=partial(_STEADY, "deviation")),
)
# ISO 4138 at constant speed, slowly increasing steer: the gradients fitted over the linear range
_RAMP = partial(_handling, "steady_state", "ramp_metric")
STEADY_STATE_RAMP_METRICS = (
    Metric("understeer_gradient", "manoeuvre.steering_wheel_angle", "run", PER_G, "deg/g",
           DEG * G, function=partial(_RAMP, "understeer")),
    Metric("roll_gradient", "vehicle.roll", "run", PER_G, "deg/g", DEG * G,
           function=partial(_RAMP, "roll")),
    Metric("sideslip_gradient", "vehicle.lateral_velocity", "run", PER_G, "deg/g", DEG * G,
           function=partial(_RAMP, "sideslip")),
    Metric("peak_lateral_accel", "vehicle.lateral_accel", "max_abs", "m/s2", "m/s2"),
    Metric("peak_roll_angle", "vehicle.roll", "max_abs", "rad", "deg", DEG),
)
# ISO 3888-2 (cosim/handling/lane_change.py): the cones the body hits, and the peaks
LANE_CHANGE_METRICS = (
    Metric("cones_hit", "vehicle.y_global", "run", "1", "1",
           function=partial(_handling, "lane_change", "cones_hit")),
    Metric("lanes_missed", "vehicle.y_global", "run", "1", "1",
           function=partial(_handling, "lane_change", "lanes_missed")),
    Metric("cone_intrusion", "vehicle.y_global", "run", "m", "mm", 1000.0,
           function=partial(_handling, "lane_change", "cone_intrusion")),
    Metric("path_deviation", "driver.path_deviation", "run", "m", "mm", 1000.0,
           function=partial(_handling, "lane_change", "path_deviation")),
    Metric("peak_steering_wheel_angle", "driver.steering_wheel_angle", "max_abs", "rad", "deg",
           DEG),
    Metric("peak_lateral_accel", "vehicle.lateral_accel", "max_abs", "m/s2", "m/s2"),
    Metric("peak_roll_angle", "vehicle.roll", "max_abs", "rad", "deg", DEG),
    Metric("peak_yaw_rate", "vehicle.yaw_rate", "max_abs", "rad/s", "deg/s", DEG),
    Metric("min_rcf", "vehicle.rcf", "min", "m2/s2", "m2/s2"),
)

STEERING_FIGURE = Figure(3, "steering_input", "manoeuvre.steering_wheel_angle",
                         "handwheel angle [deg]", DEG)
HANDLING_FIGURES = (
    STEERING_FIGURE,
    Figure(5, "roll_angle", "vehicle.roll", "roll angle [deg]", DEG),
    Figure(6, "roll_rate", "vehicle.roll_rate", "roll rate [deg/s]", DEG),
    Figure(7, "roll_accel", "vehicle.roll_accel", "roll acceleration [deg/s$^2$]", DEG),
    Figure(8, "lateral_accel", "vehicle.lateral_accel", "lateral acceleration [m/s$^2$]"),
    Figure(9, "rcf", "vehicle.rcf", "Rollover Critical Factor [m$^2$/s$^2$]"),
)
BUMP_FIGURES = (
    Figure(4, "bump_profile", "manoeuvre.road_z_fl", "road height under the front wheel [mm]",
           1000.0, "distance"),
    Figure(10, "bounce", "vehicle.bounce", "bounce $Z_s$ [mm]", 1000.0),
    Figure(11, "bounce_accel", "vehicle.bounce_accel", "bounce acceleration [m/s$^2$]"),
    Figure(12, "roll_angle", "vehicle.roll", "roll angle [deg]", DEG),
    Figure(13, "roll_accel", "vehicle.roll_accel", "roll acceleration [deg/s$^2$]", DEG),
    Figure(14, "pitch_angle", "vehicle.pitch", "pitch angle [deg]", DEG),
    Figure(15, "pitch_accel", "vehicle.pitch_accel", "pitch acceleration [deg/s$^2$]", DEG),
)

RIDE_METRICS = (   # cosim/ride/metrics.py says what each is
    Metric("rms_bounce_accel_wk", ride.BOUNCE, "run", "m/s2", "m/s2",
           function=ride.rms_bounce_accel_wk),
    Metric("rms_roll_accel_we", ride.ROLL, "run", "rad/s2", "deg/s2", DEG,
           function=ride.rms_roll_accel_we),
    Metric("rms_pitch_accel_we", ride.PITCH, "run", "rad/s2", "deg/s2", DEG,
           function=ride.rms_pitch_accel_we),
    Metric("vibration_total", ride.BOUNCE, "run", "m/s2", "m/s2", function=ride.vibration_total),
    Metric("vdv_bounce", ride.BOUNCE, "run", "m/s1.75", "m/s1.75", function=ride.vdv_bounce),
    Metric("crest_factor_bounce", ride.BOUNCE, "run", "1", "1",
           function=ride.crest_factor_bounce),
    Metric("dynamic_tyre_load", "vehicle.Fz_fl", "run", "1", "%", 100.0,
           function=ride.dynamic_tyre_load),
    Metric("rms_strut_travel", "vehicle.strut_displacement_fl", "run", "m", "mm", 1000.0,
           function=ride.rms_strut_travel),
    Metric("stroke_use", "vehicle.strut_displacement_fl", "run", "1", "%", 100.0,
           function=ride.stroke_use),
)
RIDE_FIGURES = (
    Figure(0, "road_profile", "manoeuvre.road_z_fl", "road height under the front-left wheel "
           "[mm]", 1000.0),
    Figure(0, "bounce_accel", ride.BOUNCE, "bounce acceleration, step mean [m/s$^2$]"),
    Figure(0, "roll_accel", ride.ROLL, "roll acceleration, step mean [deg/s$^2$]", DEG),
    Figure(0, "pitch_accel", ride.PITCH, "pitch acceleration, step mean [deg/s$^2$]", DEG),
    Figure(0, "tyre_load_fl", "vehicle.Fz_fl", "tyre load, front left [N]"),
    Figure(0, "strut_travel_fl", "vehicle.strut_displacement_fl",
           "strut compression, front left [mm]", 1000.0),
)
WARP_METRICS = (   # cosim/ride/warp.py
    Metric("warp_stiffness", "vehicle.Fz_fl", "run", "N/m", "kN/m", 1e-3,
           function=warp_stiffness),
    Metric("diagonal_load_split", "vehicle.Fz_fl", "run", "1", "%", 100.0,
           function=diagonal_load_split),
    Metric("peak_roll_angle", "vehicle.roll", "max_abs", "rad", "deg", DEG),
)
DRIVER_FIGURES = (
    Figure(0, "steering_input", "driver.steering_wheel_angle", "handwheel angle [deg]", DEG),
    Figure(0, "lateral_accel", "vehicle.lateral_accel", "lateral acceleration [m/s$^2$]"),
    Figure(0, "roll_angle", "vehicle.roll", "roll angle [deg]", DEG),
    Figure(0, "yaw_rate", "vehicle.yaw_rate", "yaw rate [deg/s]", DEG),
    Figure(0, "path_deviation", "driver.path_deviation", "lateral offset of the path from the "
           "CG [mm]", 1000.0),
)
LANE_CHANGE_FIGURES = tuple(Figure(f.number, f.slug, f.column, f.label, f.scale, "distance")
                            for f in DRIVER_FIGURES)
WARP_FIGURES = (
    Figure(0, "road_fl", "manoeuvre.road_z_fl", "road height under the front-left wheel [mm]",
           1000.0),
    Figure(0, "tyre_load_fl", "vehicle.Fz_fl", "tyre load, front left [N]"),
    Figure(0, "tyre_load_fr", "vehicle.Fz_fr", "tyre load, front right [N]"),
    Figure(0, "roll_angle", "vehicle.roll", "roll angle [deg]", DEG),
)

_VEHICLE = VehicleParams()   # the vehicle model's defaults (its steering ratio)
_DRIVER = DriverParams()     # the driver model's defaults
_DRIVER_OPTIONS = set(DriverParams.__dataclass_fields__) - {
    "path", "forward_speed", "wheelbase", "steering_ratio", "path_start"}
"""The driver parameters a scenario option may set (the others follow the car and the
scenario)."""


def _speed(kmh: float) -> Option:
    return Option("forward_speed", kmh / 3.6, "m/s", f"constant forward speed ({kmh:g} km/h)")


_START = Option("start_time", 1.0, "s", "time at which the manoeuvre starts")
_STOP = Option("stop_time", None, "s", "end of the run (default: the scenario's own)")
_RATIO = Option("steering_ratio", _VEHICLE.steering_ratio, "1",
                "handwheel angle / road-wheel angle")


def _amplitude(deg: float, what: str) -> Option:
    return Option("handwheel_amplitude", math.radians(deg), "rad",
                  f"{what} ({deg:g} deg; negative steers right first)")


def _rate(deg_s: float) -> Option:
    return Option("steering_rate", math.radians(deg_s), "rad/s",
                  f"handwheel rate ({deg_s:g} deg/s)")


def _driver(preview: float, response: float) -> tuple[Option, ...]:
    """The driver's options (fmus/driver, docs/driver.md) with the scenario's preview and
    response times [s]."""
    rate, angle = math.degrees(_DRIVER.max_steering_rate), math.degrees(_DRIVER.max_steering_angle)
    return (Option("preview_time", preview, "s", "driver: the path offset is taken at the CG "
                   "position predicted this far ahead"),
            Option("response_time", response, "s", "driver: time in which it applies the "
                   "handwheel correction that brings that point onto the path (below "
                   "preview_time)"),
            Option("max_steering_rate", _DRIVER.max_steering_rate, "rad/s",
                   f"driver: largest handwheel rate ({rate:g} deg/s)"),
            Option("max_steering_angle", _DRIVER.max_steering_angle, "rad",
                   f"driver: largest handwheel angle ({angle:g} deg)"))


@dataclass(frozen=True)
class Scenario:
    """A manoeuvre ready to run: manoeuvre FMU parameters, vehicle settings, duration, metrics
    and figures, plus the settings it was made from (recorded in the summary)."""

    name: str
    manoeuvre: ManoeuvreParams
    stop_time: float
    metrics: tuple[Metric, ...]
    figures: tuple[Figure, ...] = ()
    steering_ratio: float = _VEHICLE.steering_ratio
    settings: dict = field(default_factory=dict)
    vehicle: dict = field(default_factory=dict)   # the vehicle FMU parameter values it is for
    driver: DriverParams | None = None            # the path-following driver (None: open loop)

    def manoeuvre_parameters(self) -> dict:
        """Parameter values for the manoeuvre FMU."""
        m = self.manoeuvre
        return {k: getattr(m, k) for k in m.__dataclass_fields__}

    def vehicle_parameters(self) -> dict:
        """Parameter values for the vehicle FMU: the forward speed and steering ratio."""
        return {"forward_speed": self.manoeuvre.forward_speed,
                "steering_ratio": self.steering_ratio}

    def driver_parameters(self) -> dict | None:
        """Parameter values for the driver FMU, or None when the manoeuvre steers."""
        d = self.driver
        return None if d is None else {k: getattr(d, k) for k in d.__dataclass_fields__}

    def check_master(self, master) -> int:
        """:meth:`check_step` for the ``master`` settings (a
        :class:`cosim.settings.MasterSettings`) and the number of its (fixed, or with error
        control at least) steps: with error control only the master's bounds hold (the error
        control resolves the input's features itself and ends its steps on their
        breakpoints, and a run too short for the coupling monitor is stepped shorter:
        :class:`cosim.master.ErrorControl`)."""
        if master.step is not None:
            return self.check_step(master.step)
        return check_run(self.stop_time, master.max_step)

    def check_step(self, step: float) -> int:
        """The number of communication steps of this run with ``step``, or a one-line
        ValueError with the reason and the step to use: out of the master's bounds
        (:func:`cosim.master.check_run`), too coarse for a feature of the input (fewer than
        STEPS_PER_FEATURE steps over it), or too few steps for the coupling monitor to judge
        the run. Called before anything is built or instantiated."""
        steps = check_run(self.stop_time, step)
        features = [(duration / STEPS_PER_FEATURE[signal], name, signal, duration)
                    for name, (signal, duration) in input_features(self.manoeuvre).items()]
        if features:
            largest, name, signal, duration = min(features)
            if step > largest * (1.0 + 1e-6):      # the tolerance of the 6 digits shown
                raise ValueError(
                    f"communication step {step:g} s is too coarse for the {self.name}: its "
                    f"{name} lasts {duration:.6g} s; use a step of at most {largest:.6g} s "
                    f"({STEPS_PER_FEATURE[signal]} steps over a {signal} feature)")
        if steps + 1 < MIN_SAMPLES:
            raise ValueError(
                f"stop_time = {self.stop_time:g} s is only {steps} communication step(s) of "
                f"{step:g} s: the coupling monitor needs at least {MIN_SAMPLES - 1} to judge "
                f"a run; use a step of at most {self.stop_time / (MIN_SAMPLES - 1):.6g} s")
        return steps


@dataclass(frozen=True)
class ScenarioType:
    """A family of runs: its options and how they become a :class:`Scenario`."""

    name: str
    kind: str                        # ManoeuvreParams.scenario
    description: str
    options: tuple[Option, ...]
    metrics: tuple[Metric, ...]
    figures: tuple[Figure, ...]
    settle: float                    # default run time after the input has ended [s]
    size: str = "handwheel_amplitude"   # the option that scales the input: zero is no input
    path: str | None = None          # DriverParams.path: the driver steers along it (None: no
    #                                  driver); options named as DriverParams fields go to it
    master: Mapping = field(default_factory=dict)   # master settings of its runs over the
    #                          master's defaults, under a config file's and the caller's (a
    #                          fixed step where it is as accurate and faster: docs/scenarios.md)

    def master_settings(self, *layers: Mapping) -> MasterSettings:
        """The master settings of its runs: the master's defaults, its own (:attr:`master`),
        then each of ``layers`` (a config file's ``[master]``, a study run's, the caller's;
        setting name -> value) on top (:meth:`cosim.settings.MasterSettings.overlaid`)."""
        settings = MasterSettings.from_mapping(self.master)
        for layer in layers:
            settings = settings.overlaid(layer)
        return settings

    def defaults(self) -> dict:
        """Every option's default, by name."""
        return {o.name: o.default for o in self.options}

    def build(self, vehicle: dict | None = None, **values) -> Scenario:
        """The scenario for option ``values`` (missing ones take their defaults) on the car
        with vehicle FMU parameter values ``vehicle`` (its wheelbase places the rear wheels'
        road input: :func:`cosim.system.wheelbase`). A one-line ValueError for an unknown
        option, a value that is not a number or out of the manoeuvre model's range, an input of
        zero size, or a stop time before the whole input has begun (for the bump: before the
        rear wheels reach it)."""
        options = {o.name: o for o in self.options}
        unknown = set(values) - set(options)
        if unknown:
            raise ValueError(f"{self.name}: unknown option(s) {', '.join(sorted(unknown))}; "
                             f"known: {', '.join(options)}")
        checked = {}
        for key, value in values.items():
            if not (key == "stop_time" and value is None):
                try:
                    checked[key] = options[key].check(value)
                except ValueError as exc:
                    raise ValueError(f"{self.name}: {exc}") from None
        settings = {**self.defaults(), **values,   # an integer option's 3.0 becomes 3
                    **{k: v for k, v in checked.items() if isinstance(v, int)}}
        manoeuvre_fields = {k: v for k, v in settings.items()
                            if k in ManoeuvreParams.__dataclass_fields__}
        m = ManoeuvreParams(scenario=self.kind, **manoeuvre_fields,
                            wheelbase=wheelbase(vehicle), track_width=track_width(vehicle))
        if getattr(m, self.size) == 0.0:
            raise ValueError(f"{self.name}: {self.size} = 0 {options[self.size].unit} leaves "
                             "nothing to simulate: give it a non-zero value")
        stop = settings.get("stop_time")
        stop = end_time(m) + self.settle if stop is None else float(stop)
        begun, what = last_start(m)
        if not stop > begun:
            raise ValueError(f"{self.name}: stop_time = {stop:g} s must be later than "
                             f"{begun:.6g} s, when {what} (start_time = {m.start_time:g} s)")
        ratio = float(settings.get("steering_ratio", _VEHICLE.steering_ratio))
        driver = None
        if self.path is not None:   # its path begins where the car is at start_time
            driver = DriverParams(
                path=self.path, forward_speed=m.forward_speed, wheelbase=m.wheelbase,
                steering_ratio=ratio, path_start=m.forward_speed * m.start_time,
                **{k: v for k, v in settings.items() if k in _DRIVER_OPTIONS})
            if settings.get("stop_time") is None:
                stop += path_length(driver) / m.forward_speed
        return Scenario(self.name, m, stop, self.metrics, self.figures, ratio,
                        {**settings, "stop_time": stop}, dict(vehicle or {}), driver)


# FMVSS 126's runs at the fixed step, where their criteria are as accurate as with the error
# control and cheaper (measured: docs/scenarios.md, "Stepping"); the series has a time budget
FMVSS126_MASTER = {"step": FIXED_STEP}
# A random road at the fixed step, where its ride metrics (of the step-mean accelerations) are
# within 1.5 % of a 16 times finer step on both cars and far cheaper than with the error control
# (measured: docs/ride.md, "Accuracy and speed")
RANDOM_ROAD_MASTER = {"step": FIXED_STEP}

SCENARIO_TYPES = {t.name: t for t in (
    ScenarioType(
        "fishhook", "fishhook", "NHTSA-style fishhook, open loop (the paper's handling study)",
        (_speed(75.0), _amplitude(270.0, "handwheel amplitude"), _rate(720.0),
         Option("dwell", 0.25, "s", "dwell at the first peak"),
         Option("hold", 3.0, "s", "hold at the counter-steer peak"), _RATIO, _START, _STOP),
        FISHHOOK_METRICS, HANDLING_FIGURES, 1.25),
    ScenarioType(
        "fishhook_closed_loop", "fishhook_closed_loop",
        "NHTSA fishhook with roll-rate feedback: counter-steer when the roll rate falls below "
        "the threshold",
        (_speed(75.0), _amplitude(270.0, "handwheel amplitude"), _rate(720.0),
         Option("roll_rate_threshold", math.radians(1.5), "rad/s",
                "counter-steer when the roll rate falls below this (1.5 deg/s)"),
         Option("dwell", 1.0, "s", "longest dwell at the first peak"),
         Option("hold", 3.0, "s", "hold at the counter-steer peak"), _RATIO, _START, _STOP),
        FISHHOOK_METRICS, HANDLING_FIGURES, 1.25),
    ScenarioType(
        "step_steer", "step_steer", "ISO 7401 step steer: handwheel ramped to a fixed angle",
        (_speed(80.0), _amplitude(30.0, "handwheel angle"), _rate(500.0), _RATIO, _START, _STOP),
        FISHHOOK_METRICS, HANDLING_FIGURES, 4.0),
    ScenarioType(
        "slowly_increasing_steer", "step_steer",
        "FMVSS 126 slowly increasing steer: handwheel ramped at 13.5 deg/s; A, its angle at "
        "0.3 g",
        (_speed(80.0), _amplitude(50.0, "handwheel angle at the end of the ramp"), _rate(13.5),
         _RATIO, _START, _STOP),
        SIS_METRICS, HANDLING_FIGURES, 0.0, master=FMVSS126_MASTER),
    ScenarioType(   # amplitude 6.5 A, A = 22.8 deg: the conventional car's (docs/scenarios.md)
        "sine_with_dwell", "sine_with_dwell",
        "FMVSS 126 sine with dwell: 0.7 Hz sine, 0.5 s dwell at the second peak",
        (_speed(80.0), _amplitude(6.5 * 22.8, "handwheel amplitude, 6.5 A"),
         Option("frequency", 0.7, "1/s", "steering frequency"),
         Option("dwell", 0.5, "s", "dwell at the second peak"), _RATIO, _START, _STOP),
        SWD_METRICS, HANDLING_FIGURES, 2.0, master=FMVSS126_MASTER),
    ScenarioType(
        "bump", "bump", "half-sine bump under one side (the paper's ride study)",
        (_speed(20.0), Option("bump_height", 0.08, "m", "bump height"),
         Option("bump_length", 1.0, "m", "bump length along the road (NOTES.md assumption)"),
         Option("bump_side", "left", "", "wheels that meet the bump", BUMP_SIDES),
         _RATIO, Option("start_time", 1.0, "s", "time at which the front wheel reaches the bump"),
         _STOP),
        BUMP_METRICS, BUMP_FIGURES, 2.5, size="bump_height"),
    ScenarioType(
        "random_road", "random_road",
        "ISO 8608 random road: ride comfort (ISO 2631-1), road holding, suspension travel",
        (_speed(72.0), Option("road_class", "C", "", "ISO 8608 roughness class", tuple(CLASSES)),
         Option("road_roughness", 0.0, "m3", "Gd(n0) at 0.1 cycles/m instead of the class's "
                "(0: the class's)"),
         Option("road_waviness", 2.0, "1", "waviness w of Gd(n) = Gd(n0) (n/n0)^-w"),
         Option("road_seed", 1, "", "seed of the road (the same seed, the same road)"),
         Option("road_length", 500.0, "m", "road the rear wheels cover on the full profile "
                "(the metrics' stretch)"),
         Option("road_tracks", "isotropic", "", "right wheel track: an isotropic road's, the "
                "left one, the left one inverted, or the warp rig", TRACKS),
         _RATIO, Option("start_time", 0.5, "s", "time at which the front wheels reach the road"),
         _STOP),
        RIDE_METRICS, RIDE_FIGURES, 0.0, size="road_length", master=RANDOM_ROAD_MASTER),
    ScenarioType(
        "warp", "warp", "quasi-static warp of the road under the wheels: warp stiffness, "
        "diagonal load split",
        (_speed(10.0), Option("warp_amplitude", 0.1, "m", "articulation fl - fr - rl + rr of "
                              "the road at full twist"),
         Option("warp_time", 4.0, "s", "duration of the twist from flat to full"), _RATIO,
         Option("start_time", 1.0, "s", "time at which the twist starts"), _STOP),
        WARP_METRICS, WARP_FIGURES, 2.0, size="warp_amplitude"),
    ScenarioType(
        "steady_state", "straight",
        "ISO 4138 steady-state circular driving, constant radius: the driver holds the car on "
        "the circle at one speed; the steady values and gradients",
        (_speed(60.0), Option("radius", _DRIVER.radius, "m", "radius of the circle"),
         Option("turn", _DRIVER.turn, "", "direction of the circle", TURNS),
         *_driver(1.3, 0.08), _RATIO,
         Option("start_time", 0.0, "s", "time at which the circle begins (straight before)"),
         _STOP),
        STEADY_STATE_METRICS, DRIVER_FIGURES, 14.0, size="forward_speed", path="circle"),
    ScenarioType(
        "steady_state_ramp", "step_steer",
        "ISO 4138 steady-state circular driving, constant speed: the handwheel ramped slowly; "
        "the gradients over the linear range and the highest lateral acceleration",
        (_speed(80.0), _amplitude(120.0, "handwheel angle at the end of the ramp"), _rate(10.0),
         _RATIO, _START, _STOP),
        STEADY_STATE_RAMP_METRICS, HANDLING_FIGURES, 0.0),
    ScenarioType(
        "lane_change", "straight",
        "ISO 3888-2 severe lane change (obstacle avoidance): the driver follows the course's "
        "centre line at a constant entry speed; the cones the body hits",
        (_speed(60.0), Option("vehicle_width", _DRIVER.vehicle_width, "m", "vehicle width W: "
                              "the lanes are 1.1 W + 0.25, W + 1, 1.3 W + 0.25 (>= 3 m) wide"),
         Option("front_overhang", 0.85, "m", "body ahead of the front axle (the cones' "
                "check; the paper gives no body)"),
         Option("rear_overhang", 0.95, "m", "body behind the rear axle"),
         *_driver(0.6, 0.1), _RATIO,
         Option("start_time", 1.0, "s", "time at which the CG reaches the entry gate "
                "(straight before)"), _STOP),
        LANE_CHANGE_METRICS, LANE_CHANGE_FIGURES, 1.0, size="forward_speed",
        path="lane_change"),
)}


def _factory(kind: str):
    scenario_type = SCENARIO_TYPES[kind]

    def make(stop_time: float | None = None, **values) -> Scenario:
        return scenario_type.build(stop_time=stop_time, **values)

    make.__doc__ = scenario_type.description
    return make


# fishhook(stop_time=None, **options) and the others: ScenarioType.build of their type
fishhook = _factory("fishhook")
fishhook_closed_loop = _factory("fishhook_closed_loop")
step_steer = _factory("step_steer")
sine_with_dwell = _factory("sine_with_dwell")
bump = _factory("bump")
random_road = _factory("random_road")
warp = _factory("warp")
