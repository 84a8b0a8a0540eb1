"""The master's settings as data: each one's default, unit, help text and choices declared once,
checked by one function with one message format.

Two ways of stepping: error-controlled (the default: ``tolerance``, within ``min_step`` and
``max_step``) and a fixed communication ``step`` (given, it selects fixed stepping; with any of
the error control's settings, it is refused). The command line's flags (``--step``,
``--tolerance``, ``--algorithm``, ...), the ``[master]``
section of a run configuration or study file, ``master.<name>`` addresses of a sweep and
:func:`cosim.run.run_scenario` all take their settings from :class:`MasterSettings`. The
defaults were chosen by measurement: docs/cosimulation.md. Nothing here imports the master,
so the master can check its own arguments with :func:`check_setting`.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace

ALGORITHMS = ("jacobi", "gauss-seidel")
# The fixed step for a host that cannot control its steps (an SSP package's
# osp:FixedStepAlgorithm): the longest at which every standard run meets its 1 % coupling
# targets and is stable (docs/cosimulation.md).
FIXED_STEP = 2e-3
EXTRAPOLATION_ORDERS = (0, 1, 2)


def _declare(default, help: str, unit: str = "", choices: tuple = (), kind: type | None = None):
    return field(default=default, metadata={"help": help, "unit": unit, "choices": choices,
                                            "kind": kind or type(default)})


@dataclass(frozen=True)
class Setting:
    """One declared setting: its name, default (None: not given), unit ("" for none), help
    text, choices (empty: a positive number) and the type of its values."""

    name: str
    default: float | int | str | None
    unit: str
    help: str
    choices: tuple
    kind: type

    def describe(self) -> str:
        """The help text with the choices and the unit: ``coupling scheme (jacobi |
        gauss-seidel)``, ``communication step [s]``."""
        choices = f" ({' | '.join(map(str, self.choices))})" if self.choices else ""
        unit = f" [{self.unit}]" if self.unit else ""
        return f"{self.help}{choices}{unit}"

    def parse(self, text: str):
        """The value of the command-line ``text``, checked (:func:`check_setting`); a
        one-line ValueError for text that is not a number of the setting's type."""
        kind = self.kind
        try:
            value = kind(text)
        except ValueError:
            raise ValueError(f"{self.name} = {text!r} is not "
                             f"{'an integer' if kind is int else 'a number'}") from None
        return check_setting(self.name, value)


@dataclass(frozen=True)
class MasterSettings:
    """How the master steps and couples the FMUs (docs/cosimulation.md). Every value is
    checked when the settings are made (a one-line ValueError: :func:`check_setting`)."""

    step: float | None = _declare(None, "fixed communication step (given, it replaces the "
                                  "error control)", unit="s", kind=float)
    tolerance: float = _declare(1e-3, "error control: relative tolerance of the coupled "
                                "signals")
    min_step: float = _declare(1e-5, "error control: smallest communication step", unit="s")
    max_step: float = _declare(1e-2, "error control: largest communication step, also the "
                               "interval of the uniform output grid", unit="s")
    algorithm: str = _declare("jacobi", "coupling scheme", choices=ALGORITHMS)
    extrapolation: int = _declare(
        1, "order of the input extrapolation to the step midpoint, Jacobi only",
        choices=EXTRAPOLATION_ORDERS)

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(self, f.name, check_setting(f.name, getattr(self, f.name)))
        if self.extrapolation and self.algorithm != "jacobi":
            raise ValueError(f"extrapolation = {self.extrapolation!r} must be 0 with algorithm "
                             f"= {self.algorithm!r}: input extrapolation is for jacobi only")
        if self.step is None and self.algorithm != "jacobi":
            raise ValueError(f"algorithm = {self.algorithm!r} needs a fixed step: the error "
                             "control judges the jacobi scheme's extrapolated inputs; give a step")
        if self.min_step >= self.max_step:
            raise ValueError(f"min_step = {self.min_step:g} s must be less than max_step = "
                             f"{self.max_step:g} s")

    @property
    def error_controlled(self) -> bool:
        """Whether the master chooses its steps (no fixed ``step`` given)."""
        return self.step is None

    def in_effect(self) -> dict:
        """The settings that steer the run, by name (a summary's record): the fixed step,
        or the error control's tolerance and smallest and largest step; the scheme."""
        unused = ("step",) if self.error_controlled else ERROR_CONTROL
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in unused}

    @classmethod
    def from_mapping(cls, values: Mapping, where: str = "") -> MasterSettings:
        """The settings of a TOML table (``[master]``), the defaults for the keys it leaves
        out; every error starts with ``where`` (the file and section) and names the key."""
        if not isinstance(values, Mapping):
            raise ValueError(f"{where}must be a table of settings, not {values!r}")
        for key in values:
            if key not in SETTINGS:
                raise ValueError(f"{where}unknown key {key!r}; known: {', '.join(SETTINGS)}")
        try:
            _one_way_of_stepping(values)
            return cls(**values)
        except ValueError as exc:
            raise ValueError(f"{where}{exc}") from None

    def with_options(self, options) -> MasterSettings:
        """These settings with the command-line options given (an ``argparse.Namespace``
        with one attribute per setting, None where the option was not given)."""
        return self.overlaid({n: getattr(options, n, None) for n in SETTINGS}, "--")

    def overlaid(self, given: Mapping, prefix: str = "") -> MasterSettings:
        """These settings with the layer ``given`` on top (setting name -> value; None: not
        given): a layer that sets the error control's settings selects the error control
        over a fixed step beneath it, one that sets a step the fixed step; a one-line
        ValueError for a setting that does not exist and (names prefixed with ``prefix``) for
        a layer that sets both."""
        unknown = [k for k in given if k not in SETTINGS]
        if unknown:
            raise ValueError(f"unknown master setting {unknown[0]!r}; known: "
                             f"{', '.join(SETTINGS)}")
        given = {n: v for n, v in given.items() if v is not None}
        _one_way_of_stepping(given, prefix)
        if given.keys() & ERROR_CONTROL:         # this layer's error control wins
            given["step"] = None
        return replace(self, **given)


ERROR_CONTROL = ("tolerance", "min_step", "max_step")   # the settings a fixed step replaces


def _one_way_of_stepping(given: Mapping, prefix: str = "") -> None:
    """A one-line ValueError when ``given`` (setting name -> value) has a fixed step and any
    setting of the error control: each selects a way of stepping, so both cannot hold."""
    both = [prefix + n for n in ERROR_CONTROL if n in given]
    if given.get("step") is not None and both:
        raise ValueError(f"{prefix}step = {given['step']!r} s selects fixed stepping, "
                         f"{', '.join(both)} the error control: give one or the other")


SETTINGS: dict[str, Setting] = {
    f.name: Setting(f.name, f.default, f.metadata["unit"], f.metadata["help"],
                    f.metadata["choices"], f.metadata["kind"]) for f in fields(MasterSettings)}


def check_setting(name: str, value):
    """``value`` for the setting ``name`` (a float step from an integer one), or a one-line
    ValueError naming the setting, the value and what it may be: one of the choices, of
    their type (``True`` is no extrapolation order), or a positive finite number."""
    setting = SETTINGS[name]
    if value is None and setting.default is None:
        return None
    if setting.choices:
        if isinstance(value, bool) or type(value) not in {type(c) for c in setting.choices} \
                or value not in setting.choices:
            raise ValueError(f"{name} = {value!r} must be one of "
                             f"{', '.join(map(str, setting.choices))}")
        return value
    unit = f" {setting.unit}" if setting.unit else ""
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} = {value!r}{unit} must be a positive number")
    return float(value)
