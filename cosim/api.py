"""The Python API: one call from a scenario to a run with its data, units, metrics and
provenance, for notebooks and scripts; the command line (cosim.cli) is a thin layer over it.

>>> import cosim
>>> his = cosim.simulate("fishhook", suspension="his", preset="paper",
...                      hydraulics={"precharge_pressure": 8e5})
>>> his.data["vehicle.roll"]            # pandas, indexed by time [s]; his.units["vehicle.roll"]
>>> print(cosim.compare(his, cosim.simulate("fishhook", suspension="conventional")))
>>> his.save("his.parquet"); cosim.load("his.parquet")

Every input is checked before anything is simulated; a bad one is an :class:`InputError` (a
ValueError) with the command line's one-line message, a run that fails a
:class:`SimulationError`. docs/api.md documents the API.
"""
from __future__ import annotations

import functools
import hashlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

from cosim import config as configuration
from cosim import storage
from cosim.build import DEFAULT_BUILD_DIR, build_all
from cosim.master import SimulationError
from cosim.monitor import COUPLING_OSCILLATION
from cosim.result import CAVITATION, Event, Result
from cosim.results import difference, format_table, metrics, summary, summary_path, write_summary
from cosim.run import run_scenario
from cosim.scenarios import SCENARIO_TYPES, Scenario, ScenarioType
from cosim.settings import MasterSettings
from cosim.system import SUSPENSIONS, suspension_named, vehicle_system

__all__ = ["Comparison", "InputError", "Run", "Setup", "SimulationError", "Study", "compare",
           "load", "report", "setup", "simulate", "study", "write_result_set"]

REPORT = "report.html"     # a result set's interactive report (cosim.report_html)


class InputError(ValueError):
    """A bad input (scenario, option, parameter, setting, file, pattern), refused before any
    simulation with the command line's one-line message naming it, its value and what it may
    be."""


def scenario_type(name: str) -> ScenarioType:
    """The scenario ``name`` of the registry :data:`cosim.scenarios.SCENARIO_TYPES`, or an
    InputError naming the known ones."""
    if name not in SCENARIO_TYPES:
        raise InputError(f"scenario = {name!r} is not one of {', '.join(SCENARIO_TYPES)}")
    return SCENARIO_TYPES[name]


@functools.lru_cache(maxsize=32)
def _sha256(path: str, mtime_ns: int, size: int) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def fmu_hash(fmu: Path) -> str:
    """The SHA-256 of the FMU file ``fmu`` (hex), read once per version of the file."""
    info = Path(fmu).stat()
    return _sha256(str(Path(fmu).resolve()), info.st_mtime_ns, info.st_size)


@dataclass
class Setup:
    """A checked run configuration: the scenario, the master settings, the FMU parameter
    values by config section and what is recorded, for the cars ``suspensions``. Made by
    :func:`setup`; :meth:`run` simulates one car."""

    scenario: Scenario
    suspensions: tuple[str, ...]
    master: MasterSettings
    sections: dict[str, dict]
    config: configuration.Config
    switches: dict[str, dict]
    record: tuple[str, ...]
    fmus: dict[str, Path]
    build_dir: Path
    fmi: str = "2"              # the FMI version of the FMUs run ("2" or "3": the same models)

    def settings(self) -> dict:
        """Every setting of the run, as its summary records them."""
        return {"scenario": self.scenario.settings, "master": self.master.in_effect(),
                "config_file": self.config.source,
                **{section: dict(v) for section, v in self.sections.items()},
                "tyre": dict(self.sections.get("tyre", {}))}

    def instances(self, suspension: str) -> dict[str, Path]:
        """The FMU file of each instance of the car with ``suspension``, in its order."""
        return {c.name: self.fmus[c.fmu] for c in vehicle_system(
            suspension, driver=self.scenario.driver_parameters()).components}

    def run(self, suspension: str, *, reference: bool = False, allow_unstable: bool = False,
            progress: Callable[[float], None] | None = None,
            on_warning: Callable[[str], None] | None = None) -> Run:
        """Simulate the car with ``suspension`` (one of :attr:`suspensions`) and return its
        :class:`Run`. ``reference``: also solve the monolithic reference and keep the
        deviation from it; ``allow_unstable``: keep a run whose coupling the monitor finds
        oscillating (else a SimulationError); ``progress(t)`` hears of the simulated time
        [s], ``on_warning(text)`` of each warning once the run has ended."""
        if suspension not in self.suspensions:
            raise InputError(f"suspension = {suspension!r} is not one of "
                             f"{', '.join(self.suspensions)} (this setup's cars)")
        if reference and self.scenario.driver is not None:
            raise InputError(f"{self.scenario.name}: the monolithic reference has no driver "
                             "to follow the path; run it without --reference")
        parameters = self.sections.get(SUSPENSIONS[suspension].section)
        tyre, vehicle = self.sections.get("tyre", {}), self.sections.get("vehicle")
        try:
            result, log = run_scenario(self.scenario, suspension, self.master, tyre=tyre,
                                       vehicle=vehicle, suspension_parameters=parameters,
                                       build_dir=self.build_dir, progress=progress,
                                       fmi=self.fmi)
        except ValueError as exc:           # checked before the run: the step, the car
            raise InputError(str(exc)) from None
        warnings = [f"{r.instance}: {r.message}" for r in log if r.status == "warning"]
        for w in warnings if on_warning else ():
            on_warning(w)
        if result.events_of(COUPLING_OSCILLATION) and not allow_unstable:
            now = (f"a smaller --step (now {self.master.step:g} s)" if self.master.step
                   else f"a tighter --tolerance (now {self.master.tolerance:g})")
            raise SimulationError(f"{suspension}: the coupling is unstable, so the results are "
                                  f"not written; use {now}, or --allow-unstable to keep them")
        ref = deviation = None
        if reference:
            from cosim.reference import reference_solution
            from cosim.results import deviations

            solution = reference_solution(self.scenario, suspension, vehicle=vehicle,
                                          tyre=tyre, suspension_parameters=parameters)
            ref = solution.sample(result.time)
            deviation = deviations(result, ref, self.scenario.metrics, solution.dense())
        notes, cavitation = list(warnings), None
        if CAVITATION in result.flag_kinds():
            found = result.events_of(CAVITATION)
            modelled = self.switches[suspension].get("hydraulics.cavitation", True)
            cavitation = (("cavitation: yes, " if modelled else "cavitation: not modelled (the "
                           "paper's linear fluid), but ") + found[0].message if found
                          else "cavitation: no")
            notes.insert(0, cavitation)
        info = storage.column_info(self.instances(suspension))
        keep = [c for c in result.columns if c in self._kept()]
        columns = storage.selected(result.columns, self.record, keep)
        recorded = replace(result, columns=columns,
                           data=result.data[:, [result.columns.index(c) for c in columns]])
        return Run(self.scenario, suspension, recorded, metrics(result, self.scenario),
                   self.settings(), notes, warnings, self.config.preset,
                   self.switches[suspension], {"time": "s", **{c: info[c][0] for c in columns}},
                   {"time": "time", **{c: info[c][1] for c in columns}},
                   {c.fmu: fmu_hash(self.fmus[c.fmu]) for c in vehicle_system(
                       suspension, driver=self.scenario.driver_parameters()).components},
                   self.record,
                   cavitation=cavitation, reference=ref, deviations=deviation)

    def _kept(self) -> set[str]:
        """The columns recorded whatever ``record`` says: those the metrics and figures read."""
        return {m.column for m in self.scenario.metrics} | \
            {f.column for f in self.scenario.figures}


def setup(scenario: str, suspensions=None, *, preset: str | None = None,
          config: str | Path | None = None, tir: str | Path | None = None,
          master: MasterSettings | Mapping | None = None, record=None,
          build_dir: str | Path = DEFAULT_BUILD_DIR, fmi: str = "2", **settings) -> Setup:
    """Check every input of a run and build the stale FMUs; nothing is simulated.

    ``scenario``: a name of :data:`cosim.scenarios.SCENARIO_TYPES` (``fishhook``, ``bump``,
    ...); ``suspensions``: the cars (names of :data:`cosim.system.SUSPENSIONS`; default all);
    ``preset``: ``paper`` or ``physical`` (cosim.presets); ``config``: a TOML run
    configuration (``python -m cosim config``); ``tir``: a Magic Formula file for all four
    tyres; ``master``: master settings (a mapping such as ``{"step": 1e-3}`` or a
    MasterSettings); ``record``: patterns of the columns to record (``"vehicle.*,suspension.p_*"``
    or a list; default all); ``fmi``: the FMI version of the FMUs, "2" or "3" (the same
    models, the same results). ``settings``: the scenario's options in SI units
    (``handwheel_amplitude=math.radians(200)``, ``stop_time=5.0``) and FMU parameters by config
    section (``vehicle={"sprung_mass": 1400.0}``, ``tyre=...``, ``damper=...``,
    ``hydraulics=...``). Precedence: FMU defaults < preset < config file < these arguments;
    for the master: its defaults < the scenario's (:attr:`ScenarioType.master`) < config
    file < ``master``.
    Raises InputError with a one-line message for any bad input."""
    st = scenario_type(scenario)
    try:
        cars = tuple(SUSPENSIONS) if suspensions is None else \
            ((suspensions,) if isinstance(suspensions, str) else tuple(suspensions))
        for car in cars:
            suspension_named(car)
        fmus = build_all(Path(build_dir), fmi=fmi)
        cfg = (configuration.load(Path(config), fmus) if config is not None
               else configuration.Config()).with_preset(preset)
        sections = cfg.sections(fmus)
        values = dict(cfg.scenario.get(st.name, {}))
        options = [o.name for o in st.options]
        for key, given in settings.items():
            if key in configuration.FMU_SECTIONS:
                sections[key] = {**sections.get(key, {}), **_parameters(key, given, fmus)}
            elif key in options:
                if given is not None:
                    values[key] = given
            else:
                raise ValueError(f"{st.name}: unknown setting {key!r}; known: the options "
                                 f"{', '.join(options)} and the sections "
                                 f"{', '.join(configuration.FMU_SECTIONS)}")
        built = st.build(vehicle=sections.get("vehicle"), **values)
        if tir is not None:
            if not Path(tir).is_file():
                raise ValueError(f"--tir {tir}: no such file")
            sections["tyre"] = {**sections.get("tyre", {}), "tir_file": configuration.
                                absolute_file("tyre", "tir_file", str(tir), fmus)}
        base = st.master_settings(cfg.master_table)
        setup_ = Setup(built, cars, _master(base, master), sections, cfg,
                       {s: configuration.switches_in_effect(sections, s, fmus) for s in cars},
                       storage.parse_patterns(record), fmus, Path(build_dir), fmi)
        if setup_.record:
            storage.check_patterns(setup_.record, dict.fromkeys(
                c for s in cars for c in storage.column_info(setup_.instances(s))))
        return setup_
    except InputError:
        raise
    except ValueError as exc:
        raise InputError(str(exc)) from None


def _parameters(section: str, values, fmus: dict[str, Path]) -> dict:
    """The FMU parameter ``values`` of config ``section``, each checked and a file made
    absolute as in a run configuration (:func:`cosim.config.load`)."""
    if not isinstance(values, Mapping):
        raise ValueError(f"{section} = {values!r} must be a mapping of parameters to values")
    out = {}
    for name, value in values.items():
        try:
            value = configuration.check_parameter(section, name, value, fmus)
        except ValueError as exc:
            raise ValueError(f"[{section}] {exc}") from None
        out[name] = configuration.absolute_file(section, name, value, fmus)
    return out


def _master(base: MasterSettings, given) -> MasterSettings:
    """``base`` with the master settings ``given`` on top (a mapping, None values left out,
    its error control or step replacing the other beneath it: :meth:`MasterSettings.overlaid`;
    or a MasterSettings, which replaces ``base``); a ValueError for an unknown or bad one."""
    if given is None or isinstance(given, MasterSettings):
        return given or base
    if not isinstance(given, Mapping):
        raise ValueError(f"master = {given!r} must be a mapping of settings or MasterSettings")
    return base.overlaid(given)


def simulate(scenario: str, suspension: str = "his", *, reference: bool = False,
             allow_unstable: bool = False, progress: Callable[[float], None] | None = None,
             **inputs) -> Run:
    """Simulate ``scenario`` on the car with ``suspension`` and return the :class:`Run`.

    ``inputs`` are those of :func:`setup` (``preset``, ``config``, ``tir``, ``master``,
    ``record``, ``build_dir``, the scenario's options, FMU parameters by section);
    ``reference``, ``allow_unstable`` and ``progress`` those of :meth:`Setup.run`. Raises
    InputError (before anything is simulated) or SimulationError, each with one line."""
    return setup(scenario, (suspension,), **inputs).run(
        suspension, reference=reference, allow_unstable=allow_unstable, progress=progress)


@dataclass
class Run:
    """One simulated car: the recorded time histories and everything that says what they are.

    ``result`` holds the recorded columns (:class:`cosim.result.Result`: time [s], columns
    ``<instance>.<variable>``, values in SI units, the run's events); ``metrics`` the
    scenario's metrics in SI units (:attr:`metric_table` with units); ``settings`` every
    setting the run was given; ``notes`` the one-line notes of its summary (the cavitation
    finding, then the ``warnings``); ``switches`` the modelling switches in effect; ``units``
    and ``descriptions`` of every column; ``fmus`` the SHA-256 of each FMU; ``record`` the
    patterns that selected the columns. ``reference``/``deviations``: the monolithic
    reference and the deviation from it, where asked for (not saved: the deviation is kept in
    the summary)."""

    scenario: Scenario
    suspension: str
    result: Result
    metrics: dict[str, float]
    settings: dict
    notes: list[str]
    warnings: list[str]
    preset: str | None
    switches: dict
    units: dict[str, str]
    descriptions: dict[str, str]
    fmus: dict[str, str]
    record: tuple[str, ...] = ()
    cavitation: str | None = None
    reference: Result | None = None
    deviations: dict | None = None
    label: str = ""
    provenance: dict = field(default_factory=dict)   # its summary, made once, kept when loaded

    def __post_init__(self):
        self.label = self.label or self.suspension

    @property
    def events(self) -> list[Event]:
        """What happened in the run (cavitation, an unstable coupling), in the order of time."""
        return self.result.events

    @functools.cached_property
    def data(self):
        """The time histories as a pandas DataFrame indexed by ``time`` [s], a column per
        recorded output in SI units; ``data.attrs["units"]`` has each column's unit."""
        import pandas as pd

        frame = pd.DataFrame(self.result.data, columns=list(self.result.columns),
                             index=pd.Index(self.result.time, name="time"))
        frame.attrs["units"] = dict(self.units)
        return frame

    @property
    def metric_table(self):
        """The metrics as a DataFrame: value and unit (SI), and in display units."""
        import pandas as pd

        ms = self.scenario.metrics
        return pd.DataFrame({"value": [self.metrics[m.name] for m in ms],
                             "unit": [m.unit for m in ms],
                             "display": [self.metrics[m.name] * m.display_scale for m in ms],
                             "display_unit": [m.display_unit for m in ms]},
                            index=pd.Index([m.name for m in ms], name="metric"))

    def summary(self) -> dict:
        """The run's summary (as in a result set's summary JSON, for this car alone): what
        :meth:`save` keeps in the file. A loaded run keeps the one it was saved with."""
        if not self.provenance:
            self.provenance = summary_of({self.suspension: self})
        return self.provenance

    def plot(self, *columns: str, ax=None, **style):
        """Plot ``columns`` (default: the scenario's figure columns that were recorded) against
        time on ``ax`` (default: new axes), each labelled with this run's label and its unit;
        ``style`` goes to matplotlib. Returns the axes (plot another run on them to compare)."""
        import matplotlib.pyplot as plt

        columns = columns or tuple(f.column for f in self.scenario.figures
                                   if not f.column.startswith("manoeuvre."))[:1]
        missing = [c for c in columns if c not in self.result.columns]
        if missing:
            raise InputError(f"column {missing[0]!r} was not recorded; recorded: "
                             f"{', '.join(self.result.columns[:5])}, ...")
        if ax is None:
            _, ax = plt.subplots(figsize=(7.0, 3.6), layout="constrained")
        for c in columns:
            ax.plot(self.result.time, self.result[c], label=f"{self.label}: {c} "
                    f"[{self.units.get(c, '')}]", **style)
        ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
        return ax

    def save(self, path: str | Path) -> Path:
        """Write the run to the Parquet file ``path`` (``.parquet``): its time histories with
        their units and descriptions, and its summary (settings, metrics, events, notes,
        package version, FMU hashes) in the file's metadata; :func:`load` reads it back."""
        path = Path(path)
        if path.suffix != storage.SUFFIX["parquet"]:
            raise InputError(f"{path}: a run is saved as .parquet (it keeps the units and "
                             "settings); a result set folder can hold CSV: write_result_set")
        storage.write(self.result, path, "parquet", self.units, self.descriptions,
                      self.summary())
        return path

    def report(self, path: str | Path, *others: Run) -> Path:
        """Write the interactive HTML report of this run and ``others`` to ``path``."""
        return report([self, *others], path)

    def _repr_html_(self) -> str:
        table = self.metric_table[["display", "display_unit"]].to_html()
        return (f"<b>{self.scenario.name}, {self.label}</b>: {len(self.result.time)} samples, "
                f"{len(self.result.columns)} columns, {len(self.events)} event(s){table}")


def summary_of(runs: Mapping[str, Run]) -> dict:
    """The summary of ``runs`` of one scenario and setup, by suspension (the result set's
    summary JSON, :func:`cosim.results.summary`), with each car's warnings, column units,
    FMU hashes, the record patterns and, where computed, the deviation from the reference."""
    first = next(iter(runs.values()))
    data = summary(first.scenario, {k: r.metrics for k, r in runs.items()}, first.settings,
                   {k: r.notes for k, r in runs.items()}, {k: r.result for k, r in runs.items()},
                   preset=first.preset, switches={k: r.switches for k, r in runs.items()})
    data["warnings"] = {k: r.warnings for k, r in runs.items()}
    data["units"] = {k: r.units for k, r in runs.items()}
    data["fmus"] = {k: r.fmus for k, r in runs.items()}
    data["record"] = list(first.record)
    if any(r.deviations for r in runs.values()):
        data["reference"] = {k: r.deviations for k, r in runs.items() if r.deviations}
    return data


def _run_from(data: dict, suspension: str, frame, units: dict, descriptions: dict,
              provenance: dict | None) -> Run:
    """The :class:`Run` of ``suspension`` in the summary ``data`` with its recorded ``frame``."""
    try:
        settings = data["settings"]
        scenario = scenario_type(data["scenario"]).build(vehicle=settings.get("vehicle"),
                                                         **settings["scenario"])
        result = Result(frame.index.to_numpy(dtype=float), [str(c) for c in frame.columns],
                        frame.to_numpy(dtype=float),
                        [Event(**e) for e in data["events"][suspension]])
        return Run(scenario, suspension, result,
                   {k: v["value"] for k, v in data["metrics"][suspension].items()}, settings,
                   list(data["notes"][suspension]), list(data["warnings"][suspension]),
                   data["preset"], dict(data["switches"][suspension]),
                   units or dict(data["units"][suspension]),
                   descriptions or {c: "" for c in data["units"][suspension]},
                   dict(data["fmus"][suspension]), tuple(data["record"]),
                   deviations=data.get("reference", {}).get(suspension),
                   provenance=provenance or {})
    except (KeyError, TypeError) as exc:
        raise InputError(f"not a result of this toolkit: its summary has no {exc}") from None


def load(path: str | Path):
    """A saved run (a ``.parquet`` file of :meth:`Run.save` or of a result set) as a
    :class:`Run`, or a result set folder (``results/fishhook``, Parquet or CSV) as a dict of
    runs by suspension. An InputError for anything else."""
    path = Path(path)
    try:
        if path.is_dir():
            summaries = sorted(path.glob("*_summary.json"))
            if len(summaries) != 1:
                raise ValueError(f"{path}: not a result set (no single *_summary.json)")
            import json

            data = json.loads(summaries[0].read_text())
            runs = {}
            for car in data["metrics"]:
                stem = f"{data['scenario']}_{car}"
                files = [p for fmt in storage.FORMATS
                         if (p := storage.path_for(path, stem, fmt)).is_file()]
                if not files:
                    raise ValueError(f"{path}: no data file of {car} ({stem}.parquet or .csv)")
                frame, units, descriptions, meta = storage.read(files[0])
                runs[car] = _run_from(data, car, frame, units, descriptions, meta or None)
            return runs
        frame, units, descriptions, meta = storage.read(path)
        if not meta:
            raise ValueError(f"{path}: a CSV file has no units or settings; load its result set "
                             "folder instead")
        suspension = next(iter(meta["metrics"]))
        return _run_from(meta, suspension, frame, units, descriptions, meta)
    except InputError:
        raise
    except ValueError as exc:
        raise InputError(str(exc)) from None


@dataclass
class Comparison:
    """Two or more runs of one scenario side by side: :attr:`table` (a DataFrame in display
    units, with the first run's difference from the second in percent when there are two);
    ``str()`` is the command line's table."""

    scenario: Scenario
    values: dict[str, dict[str, float]]

    @property
    def table(self):
        import pandas as pd

        names = list(self.values)
        ms = self.scenario.metrics
        frame = pd.DataFrame({"unit": [m.display_unit for m in ms],
                              **{n: [self.values[n][m.name] * m.display_scale for m in ms]
                                 for n in names}},
                             index=pd.Index([m.name for m in ms], name="metric"))
        if len(names) == 2:
            frame["difference_percent"] = [difference(self.values[names[0]][m.name],
                                                      self.values[names[1]][m.name]) for m in ms]
        return frame

    def __str__(self) -> str:
        return format_table(self.scenario, self.values, list(self.values))

    def _repr_html_(self) -> str:
        return self.table.to_html(float_format=lambda v: f"{v:.4g}")


def compare(a: Run, b: Run, *others: Run) -> Comparison:
    """The metrics of runs of one scenario side by side (:class:`Comparison`), labelled with
    each run's :attr:`Run.label` (made unique); ``str()`` of it is the command line's table.
    An InputError for runs of different scenarios."""
    runs = [a, b, *others]
    if len({r.scenario.name for r in runs}) != 1:
        raise InputError("compare: the runs are of different scenarios: "
                         f"{', '.join(r.scenario.name for r in runs)}")
    labels = [r.label for r in runs]
    labels = [f"{n} ({k + 1})" if labels.count(n) > 1 else n for k, n in enumerate(labels)]
    return Comparison(a.scenario, {n: r.metrics for n, r in zip(labels, runs)})


def report(runs, path: str | Path) -> Path:
    """Write the interactive HTML report (self-contained, no server or network) of ``runs``
    (a list of runs of one scenario, or a dict label -> run) to ``path``; returns it."""
    from cosim.report_html import run_report

    runs = runs if isinstance(runs, Mapping) else {r.label: r for r in runs}
    path = Path(path)
    run_report(dict(runs), path)
    return path


def write_result_set(runs: Mapping[str, Run], folder: Path, *, fmt: str = storage.DEFAULT_FORMAT,
                     plots: bool = True) -> list[Path]:
    """Write the result set of ``runs`` (by suspension, one scenario) into ``folder``: each
    car's ``<scenario>_<suspension>.parquet`` (or ``.csv``, ``fmt``), the summary JSON and,
    with ``plots``, the figures (PNG) and :data:`REPORT`. Returns the files written."""
    first = next(iter(runs.values()))
    folder = Path(folder)
    written = []
    for car, run in runs.items():
        path = storage.path_for(folder, f"{first.scenario.name}_{car}", fmt)
        storage.write(run.result, path, fmt, run.units, run.descriptions, run.summary())
        written.append(path)
    path = summary_path(folder, first.scenario)
    write_summary(summary_of(runs), path)
    written.append(path)
    if plots:
        from cosim.reports import plot_all

        references = {k: r.reference for k, r in runs.items() if r.reference is not None}
        written += plot_all(first.scenario, {k: r.result for k, r in runs.items()}, folder,
                            references)
        written.append(report(dict(runs), folder / REPORT))
    return written


@dataclass
class Study:
    """A design study that has run (:func:`study`): its folder ``out``, the printed
    ``summary`` text and the :class:`cosim.sweep.Outcome`; :attr:`table` reads its results."""

    out: Path
    summary: str
    outcome: object

    @property
    def table(self):
        """The results table (``results.parquet``) as a DataFrame: a row per run, the swept
        settings and the metrics in SI units (``attrs["units"]``)."""
        from cosim.sweep.report import PARQUET

        frame, units, _, _ = storage.read_table(self.out / PARQUET)
        frame.attrs["units"] = units
        return frame

    @property
    def report(self) -> Path:
        """The study's report.html."""
        from cosim.sweep.report import REPORT

        return self.out / REPORT


def study(config: str | Path, out: str | Path | None = None, *, workers: int | None = None,
          scheduler: str | None = None, resume: bool = False, force: bool = False,
          plots: bool = True, build_dir: str | Path = DEFAULT_BUILD_DIR) -> Study:
    """Run the design study of the TOML file ``config`` (docs/sweeps.md; ``python -m cosim
    sweep --example`` prints one) on Dask, as ``python -m cosim sweep`` does, into ``out``
    (default ``results/<file name>``): ``workers`` processes of an embedded cluster or the
    cluster at ``scheduler``; ``resume``/``force`` as the options of that name; ``plots``:
    pareto.png and report.html. Returns the :class:`Study`. InputError for a bad study."""
    from cosim.outputs import usable_folder
    from cosim.sweep import load_study, run_study

    config = Path(config)
    try:
        if resume and force:
            raise ValueError("--resume and --force exclude each other")
        folder = usable_folder(Path("results") / config.stem if out is None else out)
        fmus = build_all(Path(build_dir))
        checked = load_study(config, fmus)
        outcome = run_study(checked, folder, scheduler=scheduler, workers=workers,
                            resume=resume, force=force, build_dir=Path(build_dir), summary=True,
                            plot=plots)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    return Study(folder, outcome.summary, outcome)
