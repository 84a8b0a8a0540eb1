"""Run configuration from a TOML file: vehicle, tyre, damper, hydraulic, scenario and master
settings, and a ``preset`` (cosim.presets). ``python -m cosim config`` prints the complete
default file.

The FMU sections hold FMU parameters by their FMI names, so the FMUs' own model descriptions
are the single source of names, units, descriptions, defaults and allowed values (the
declarations of fmus/declarations.py): a value is checked here with the FMU's own check and
message (:func:`check_parameter`), and again by the FMU when it initialises.
"""
from __future__ import annotations

import functools
import os
import stat
import tomllib
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from xml.etree import ElementTree

from cosim.presets import PRESETS, preset_named, switches
from cosim.scenarios import SCENARIO_TYPES
from cosim.settings import SETTINGS, MasterSettings
from cosim.system import SUSPENSIONS
from fmus.declarations import Declaration, from_variable

# config section -> FMU, and the FMU parameters a section may not set (the scenario sets them)
FMU_SECTIONS = {"vehicle": "vehicle9dof", "tyre": "tyre_mf",
                **{s.section: s.fmu for s in SUSPENSIONS.values()}}
_NOT_CONFIGURABLE = {"vehicle": {"forward_speed", "steering_ratio"}, "tyre": {"side"}}


@dataclass
class Config:
    """Everything a run can be told besides the command line."""

    master_table: dict = field(default_factory=dict)  # the [master] table, checked
    scenario: dict = field(default_factory=dict)     # scenario name -> {option: value}
    fmus: dict = field(default_factory=dict)         # section -> {parameter: value}
    source: str = "defaults"
    preset: str | None = None                        # a name of cosim.presets.PRESETS

    def with_preset(self, name: str | None) -> Config:
        """This configuration with the preset ``name`` instead of its own (None: keep its
        own; the command line's ``--preset`` wins over the file's); a one-line ValueError
        for an unknown one."""
        return self if name is None else replace(self, preset=preset_named(name).name)

    def sections(self, fmus: dict[str, Path]) -> dict[str, dict]:
        """The FMU parameter values a run is given, by section: the preset's (checked
        against the declarations of the built ``fmus``) beneath this file's own."""
        preset = preset_named(self.preset).parameters(
            lambda section: declarations(section, fmus)) if self.preset else {}
        return {s: {**preset.get(s, {}), **self.fmus.get(s, {})} for s in FMU_SECTIONS
                if s in preset or s in self.fmus}


# Largest configuration or study file read (the complete default configuration is 10 kB).
MAX_TOML_BYTES = 1 << 20


def read_toml(path: Path) -> dict:
    """A TOML file's content. A one-line ValueError for a missing file, one that is not a
    regular file (checked before opening: a FIFO would block, a device never end), one
    larger than MAX_TOML_BYTES (at most one byte more is read, should it grow) and
    malformed TOML."""
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            raise ValueError(f"--config {path}: not a regular file")
        # non-blocking, and checked again once open, in case a FIFO replaced the file
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                raise ValueError(f"--config {path}: not a regular file")
            data = fh.read(MAX_TOML_BYTES + 1)
    except FileNotFoundError:
        raise ValueError(f"--config {path}: no such file") from None
    except OSError as exc:
        raise ValueError(f"--config {path}: cannot read it: {exc.strerror}") from None
    if len(data) > MAX_TOML_BYTES:
        raise ValueError(f"--config {path}: larger than {MAX_TOML_BYTES} bytes, the most a "
                         "configuration file may have")
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise ValueError(f"--config {path}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None


def load(path: Path, fmus: dict[str, Path]) -> Config:
    """Read and check the TOML config at ``path``: the FMU sections' values against the
    declarations of the built ``fmus`` (FMU name -> file; :func:`check_parameter`), file
    parameters made absolute (:func:`absolute_file`). Every error is a one-line ValueError
    naming the file, the section and the key."""
    path = Path(path)
    data = read_toml(path)
    known = {"master", "scenario", *FMU_SECTIONS}
    for key in data:
        if key not in known and key != "preset":
            raise ValueError(f"{path}: unknown section [{key}]; known: {', '.join(sorted(known))}"
                             " (and the key preset)")
    cfg = Config(source=str(path))
    if "preset" in data:
        try:
            cfg = cfg.with_preset(data["preset"])
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None
    MasterSettings.from_mapping(data.get("master", {}), f"{path}: [master] ")   # checked
    cfg.master_table = dict(data["master"]) if "master" in data else {}
    for name, values in data.get("scenario", {}).items():
        if name not in SCENARIO_TYPES:
            raise ValueError(f"{path}: unknown scenario [scenario.{name}]; known: "
                             f"{', '.join(SCENARIO_TYPES)}")
        options = {o.name: o for o in SCENARIO_TYPES[name].options}
        for key, value in values.items():
            if key not in options:
                raise ValueError(f"{path}: [scenario.{name}] unknown option {key!r}; known: "
                                 f"{', '.join(options)}")
            try:
                value = options[key].check(value)
            except ValueError as exc:
                raise ValueError(f"{path}: [scenario.{name}] {exc}") from None
            cfg.scenario.setdefault(name, {})[key] = value
    for section in FMU_SECTIONS:
        if section not in data:
            continue
        if not isinstance(data[section], dict):
            raise ValueError(f"{path}: [{section}] must be a table of parameters")
        for key, value in data[section].items():
            try:
                value = check_parameter(section, key, value, fmus)
            except ValueError as exc:
                raise ValueError(f"{path}: [{section}] {exc}") from None
            cfg.fmus.setdefault(section, {})[key] = absolute_file(section, key, value, fmus)
    return cfg


# the FMU parameters that name a file, by config section
def absolute_file(section: str, name: str, value, fmus: dict[str, Path]):
    """``value`` of parameter ``name`` of ``section`` as an absolute path where the FMU declares
    that it names a file and it names an existing one, so that an FMU running in another
    folder (a Dask worker) reads the same file; any other value as it is."""
    if declarations(section, fmus)[name].file and value and Path(value).is_file():
        return str(Path(value).resolve())
    return value


def declarations(section: str, fmus: dict[str, Path]) -> dict[str, Declaration]:
    """The parameters a config section may set (``section``: a key of FMU_SECTIONS), by name
    in the FMU's order, each with its declaration (type, default, unit, description, range,
    choices) as the model description of the built FMU ``fmus[FMU_SECTIONS[section]]``
    carries it (fmus/declarations.py). A ValueError for an unknown section."""
    if section not in FMU_SECTIONS:
        raise ValueError(f"unknown section [{section}]; known: {', '.join(FMU_SECTIONS)}")
    skip = _NOT_CONFIGURABLE.get(section, set())
    return {name: d for name, d in _declared(Path(fmus[FMU_SECTIONS[section]])).items()
            if name not in skip}


def switches_in_effect(sections: dict[str, dict], suspension: str,
                       fmus: dict[str, Path]) -> dict[str, object]:
    """The value in effect of every switch (cosim.presets.SWITCHES) of the car with
    ``suspension`` when its FMUs are given the parameter values ``sections`` (section ->
    values; :meth:`Config.sections`): the given value, else the default the built ``fmus``
    declare, by ``<section>.<parameter>``."""
    others = {s.section for s in SUSPENSIONS.values() if s.name != suspension}
    return switches(sections, lambda section: declarations(section, fmus),
                    tuple(s for s in FMU_SECTIONS if s not in others))


def check_parameter(section: str, name: str, value, fmus: dict[str, Path]) -> object:
    """``value`` of parameter ``name`` of config section ``section`` as the FMU takes it (an
    int stays an int; an int for a Real becomes a float), checked against the FMU's own
    declaration (:func:`declarations`): refused with the one-line ValueError the FMU gives at
    initialisation, e.g. ``sprung_mass = -1.0 kg is outside the allowed range (0, 100000]``,
    or ``unknown parameter 'x'; known: ...`` (no file or section prefix: callers add theirs)."""
    declared = declarations(section, fmus)
    if name not in declared:
        raise ValueError(f"unknown parameter {name!r}; known: {', '.join(declared)}")
    return declared[name].check(value)


def _declared(fmu: Path) -> dict[str, Declaration]:
    """Every parameter's declaration in the model description of the FMU file ``fmu``."""
    info = fmu.stat()
    return _read_declarations(str(fmu.resolve()), info.st_mtime_ns, info.st_size)


@functools.lru_cache(maxsize=32)
def _read_declarations(fmu: str, mtime_ns: int, size: int) -> dict[str, Declaration]:
    """:func:`_declared` for one version of the file (a rebuilt FMU is read again)."""
    with zipfile.ZipFile(fmu) as archive:
        md = ElementTree.fromstring(archive.read("modelDescription.xml"))
    return {sv.get("name"): from_variable(sv) for sv in md.find("ModelVariables")
            if sv.get("causality") == "parameter"}


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _line(name: str, value, comment: str) -> str:
    """``name = value  # comment``; a value of None (not given) as a commented-out line."""
    if value is None:
        return f"# {name} = ...".ljust(40) + f"  # {comment}; not given by default"
    return f"{name} = {_toml_value(value)}".ljust(40) + f"  # {comment}"


def _commented(line: str) -> str:
    return line if line.startswith("#") else f"# {line}"


def default_text(fmus: dict[str, Path]) -> str:
    """The complete default configuration, every value with its unit and meaning; the FMU
    sections as the built ``fmus`` (FMU name -> file) declare their parameters."""
    out = ["# his-cosim run configuration: every setting with its default (SI units).",
           "# Use with: python -m cosim <scenario> --config FILE; command-line options win.",
           "", "# The modelling switches set together (cosim.presets; beneath the sections below):",
           *(f"#   {p.name}: {p.description}" for p in PRESETS.values()),
           "# preset = \"paper\"                  # default: none, the model's defaults",
           "", "[master]",
           "# The master's defaults, commented out: a scenario may have its own beneath this",
           "# table (the FMVSS 126 runs: a fixed step of 2 ms; docs/scenarios.md).",
           *(_commented(_line(s.name, s.default, s.describe())) for s in SETTINGS.values())]
    for name, st in SCENARIO_TYPES.items():
        out += ["", f"[scenario.{name}]", f"# {st.description}"]
        for o in st.options:
            if o.default is None:
                out.append(f"# {o.name} = ...".ljust(40) + f"  # {o.help} [{o.unit}]")
            else:
                choices = f" ({' | '.join(o.choices)})" if o.choices else ""
                unit = f" [{o.unit}]" if o.unit else ""
                out.append(_line(o.name, o.default, f"{o.help}{choices}{unit}"))
    for section, fmu in FMU_SECTIONS.items():
        out += ["", f"[{section}]", f"# parameters of the {fmu} FMU"]
        for d in declarations(section, fmus).values():
            unit = f" [{d.unit}]" if d.unit else ""
            allowed = f", allowed {d.interval}" if d.ranged else ""
            choices = f" ({' | '.join(d.choices)})" if d.choices else ""
            out.append(_line(d.name, d.default, f"{d.description}{choices}{unit}{allowed}"))
    return "\n".join(out) + "\n"
