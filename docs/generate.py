"""Regenerate the figures and tables of docs/results.md (about 80 s on the 2-core machine):

    python docs/generate.py

1. the paper's two studies (fishhook, bump), both cars, for each preset of cosim.presets
   (``paper``, ``physical``), through the command line (the bump with the monolithic
   reference too: its cavitating HIS run is not converged at the default step): figures and
   summary into docs/figures/<preset>/<scenario>/ (the CSVs are read for the measures the
   summary has not, then deleted: the figures and summaries are what the page shows);
2. per study, the paper's claims (paraphrased) with each preset's measured numbers and whether
   they are reproduced;
3. the effect of each switch (cosim.presets.SWITCHES), flipped alone from the physical preset,
   on every metric of both studies, both cars;
4. the bump sensitivity study, both presets: the HIS / conventional ratio of the bump metrics
   for other bump lengths and heights and a larger tyre damping;
5. the limits study (``python docs/generate.py limits`` runs it alone, about 20 min on the 2
   cores shared with other jobs): the example optimiser study
   (cosim/sweep/example_optimise.toml) and a Sobol' sweep of the same file, as many designs
   each; the found front drawn over the sampled one (docs/figures/limits/fronts.png), the
   hypervolumes, and what the designs of the found front give up against the baseline H2
   design;
6. the ride study (``python docs/generate.py ride`` runs it alone, 24 min on the 2 cores shared
   with other jobs, load average 10-13): both cars on ISO 8608 roads of classes A to D at 50
   and 100 km/h, the ride metrics of cosim/ride.

Every run at the master's default settings (the ride study: a fixed 1 ms); the tables are
printed as markdown.

The standard handling tests (FMVSS 126 and NHTSA's fishhook series, both cars, through the
command line; their figures into docs/figures/handling/) run alone with
``python docs/generate.py handling``.
"""
from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim import config as configuration
from cosim.build import build_all
from cosim.cli import main as cli
from cosim.master import SimulationError
from cosim.modes import his_roll_stiffness
from cosim.monitor import COUPLING_OSCILLATION
from cosim.presets import PRESETS, SWITCHES
from cosim.result import CAVITATION
from cosim.results import csv_path, metrics, summary_path
from cosim.run import run_scenario
from cosim.scenarios import SCENARIO_TYPES, Scenario, bump
from cosim.system import SUSPENSIONS
from fmus.manoeuvre.model import end_time
from fmus.vehicle9dof.model import VehicleParams

FIGURES = Path(__file__).resolve().parent / "figures"
STUDIES = ("fishhook", "bump")
WITH_REFERENCE = ("bump",)
"""The studies run with the monolithic reference beside them (the fishhook's co-simulation is
within 1.4 % of it on every metric: docs/tyre.md)."""
CARS = tuple(SUSPENSIONS)                   # the HIS car first, as in every table
CLEARLY = 0.10
"""The paper's words as numbers: "clearly / significantly" smaller or larger = by more than
10 %; "about the same / similar" = within 10 %; "slightly" larger = by 0 to 10 %."""
ONSET = 0.2
"""[s] after the steering starts: the fishhook's steering-onset jolt (both cars' roll
acceleration peak with steady-state tyres, at 1.05 s) is over (docs/tyre.md)."""


@dataclass
class Study:
    """One study run with one preset: the scenario, the FMU parameters the preset gives, the
    metrics per car (SI), the time series the claims need beyond them, per car, and the
    deviation from the monolithic reference per car (cosim.results.deviations; None: not run)."""

    scenario: Scenario
    sections: dict[str, dict]
    values: dict[str, dict[str, float]]
    series: dict[str, dict[str, np.ndarray]]
    reference: dict[str, dict] | None


def read_columns(path: Path, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The columns ``names`` (and ``time``) of a result CSV (cosim.results.write_csv)."""
    header = path.read_text().split("\n", 1)[0].split(",")
    wanted = ("time", *names)
    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=[header.index(n) for n in wanted])
    return dict(zip(wanted, data.T, strict=True))


def run_studies(fmus: dict[str, Path]) -> dict[str, dict[str, Study]]:
    """Both studies for every preset through the command line (figures, summaries); the
    studies by preset and scenario name. A failed run is a RuntimeError."""
    out = {}
    for preset in PRESETS:
        sections = configuration.Config().with_preset(preset).sections(fmus)
        for name in STUDIES:
            if cli([name, "--preset", preset, "--out", str(FIGURES / preset), "--force",
                    *(["--reference"] if name in WITH_REFERENCE else [])]):
                raise RuntimeError(f"python -m cosim {name} --preset {preset} failed")
            scenario = SCENARIO_TYPES[name].build(vehicle=sections.get("vehicle"))
            folder = FIGURES / preset / name
            data = json.loads(summary_path(folder, scenario).read_text())
            values = {car: {m: v["value"] for m, v in data["metrics"][car].items()}
                      for car in CARS}
            series = {}
            for car in CARS:
                path = csv_path(folder, scenario, car)
                series[car] = read_columns(path, ("vehicle.roll_accel", "vehicle.pitch"))
                path.unlink()
            out.setdefault(preset, {})[name] = Study(scenario, sections, values, series,
                                                     data.get("reference"))
    return out


def late_roll_accel(study: Study, car: str) -> float:
    """Peak |roll acceleration| [rad/s^2] after the steering-onset jolt (:data:`ONSET`)."""
    s = study.series[car]
    late = s["time"] >= study.scenario.manoeuvre.start_time + ONSET
    return float(np.abs(s["vehicle.roll_accel"][late]).max())


def pitch_ringing(study: Study, car: str) -> tuple[float, float]:
    """The pitch's first extremum [rad] once the rear wheel has left the bump (its overshoot)
    and the ratio of the next extremum to it (the decay per half cycle; smaller = better
    damped). A ValueError if the run ends before two extrema."""
    s = study.series[car]
    after = s["time"] > end_time(study.scenario.manoeuvre)
    pitch = s["vehicle.pitch"][after]
    slope = np.sign(np.diff(pitch))
    turns = np.flatnonzero(slope[1:] != slope[:-1]) + 1
    if len(turns) < 2:
        raise ValueError(f"{car}: the pitch has fewer than two extrema after the bump")
    first, second = pitch[turns[0]], pitch[turns[1]]
    return abs(float(first)), abs(float(second / first))


def bar_roll_stiffness(sections: dict[str, dict]) -> float:
    """[N m/rad] the anti-roll bars' (front + rear), of the vehicle the sections give."""
    v = VehicleParams(**sections.get("vehicle", {}))
    return v.arb_front + v.arb_rear


@dataclass(frozen=True)
class Claim:
    """A claim of the paper (paraphrased), what counts as reproducing it (``holds`` of the
    relative difference HIS / other - 1) and what is measured: a ``metric`` of the study (also
    in the reference, where the study has it), or ``measure(study)`` -> (the HIS's value, the
    other's, display scale, display unit)."""

    text: str
    criterion: str
    holds: Callable[[float], bool]
    metric: str | None = None
    measure: Callable[[Study], tuple[float, float, float, str]] | None = None

    def measured(self, study: Study, reference: bool = False):
        """(HIS, other, scale, unit) in the co-simulation or in the ``reference`` (None: the
        study has none, or the measure is not a metric)."""
        if self.metric is None:
            return None if reference else self.measure(study)
        if reference and not study.reference:
            return None
        m = next(m for m in study.scenario.metrics if m.name == self.metric)
        value = (lambda car: study.reference[car][m.name]["reference"]) if reference else \
            (lambda car: study.values[car][m.name])
        return value("his"), value("conventional"), m.display_scale, m.display_unit


DEG = 180.0 / np.pi
BELOW, ABOVE = "HIS > 10 % below", "HIS > 10 % above"
CLAIMS = {
    "fishhook": (
        Claim("the HIS car rolls clearly less (roll angle)", BELOW, lambda r: r < -CLEARLY,
              "peak_roll_angle"),
        Claim("... with a clearly smaller roll rate", BELOW, lambda r: r < -CLEARLY,
              "peak_roll_rate"),
        Claim("... and roll acceleration (the roll response of Figs. 5-7; the abstract lists "
              "it among the HIS's advantages)", BELOW, lambda r: r < -CLEARLY,
              "peak_roll_accel"),
        Claim("... the roll acceleration after the steering-onset jolt (t > start + 0.2 s)",
              BELOW, lambda r: r < -CLEARLY,
              measure=lambda s: (late_roll_accel(s, "his"), late_roll_accel(s, "conventional"),
                                 DEG, "deg/s2")),
        Claim("the lateral acceleration is hardly affected (rigid-body cornering dominates)",
              "within 10 %", lambda r: abs(r) <= CLEARLY, "peak_lateral_accel"),
        Claim("the RCF curves are close, but the conventional car's is lower in the critical "
              "low-RCF phase", "HIS min. RCF larger", lambda r: r > 0, "min_rcf"),
        Claim("the anti-roll bars give much less roll stiffness than the HIS (HIS vs bars; "
              "static, as the bars are counted)", "HIS larger than the bars", lambda r: r > 0,
              measure=lambda s: (his_roll_stiffness(s.sections.get("hydraulics"),
                                                    s.sections.get("vehicle")),
                                 bar_roll_stiffness(s.sections), 1e-3, "kN m/rad")),
    ),
    "bump": (
        Claim("the HIS car bounces slightly more", "HIS 0 to 10 % above",
              lambda r: 0 < r <= CLEARLY, "peak_bounce"),
        Claim("the HIS car rolls significantly more (roll angle)", ABOVE, lambda r: r > CLEARLY,
              "peak_roll_angle"),
        Claim("... and roll acceleration", ABOVE, lambda r: r > CLEARLY, "peak_roll_accel"),
        Claim("the pitch responses are similar", "within 10 %", lambda r: abs(r) <= CLEARLY,
              "peak_pitch_angle"),
        Claim("the HIS pitch is a little better damped: overshoot once the rear wheel has "
              "left the bump", "HIS smaller", lambda r: r < 0,
              measure=lambda s: (pitch_ringing(s, "his")[0], pitch_ringing(s, "conventional")[0],
                                 DEG, "deg")),
        Claim("... and its decay per half cycle (next extremum / overshoot)", "HIS smaller",
              lambda r: r < 0,
              measure=lambda s: (pitch_ringing(s, "his")[1], pitch_ringing(s, "conventional")[1],
                                 1.0, "")),
    ),
}


def _verdict(holds: bool) -> str:
    return "reproduced" if holds else "**not reproduced**"


def claims_table(name: str, studies: dict[str, dict[str, Study]]) -> str:
    """Markdown: each claim of study ``name`` with every preset's measurement and verdict; where
    the reference's ratio differs by more than a percentage point, it too."""
    head = "| the paper says | reproduced if | " + " | ".join(
        f"`{p}`: HIS vs conv. | `{p}`" for p in PRESETS) + " |"
    lines = [head, "|---|---|" + "---|---|" * len(PRESETS)]
    for claim in CLAIMS[name]:
        cells = []
        for preset in PRESETS:
            study = studies[preset][name]
            his, other, scale, unit = claim.measured(study)
            rel = his / other - 1.0
            shown = f"{his * scale:.4g} vs {other * scale:.4g}{' ' + unit if unit else ''} " \
                    f"({rel * 100:+.1f} %"
            verdict = _verdict(claim.holds(rel))
            ref = claim.measured(study, reference=True)
            if ref and abs(ref[0] / ref[1] - 1.0 - rel) > 0.01:
                ref_rel = ref[0] / ref[1] - 1.0
                shown += f"; reference {ref_rel * 100:+.1f} %"
                if claim.holds(ref_rel) != claim.holds(rel):
                    verdict += f" (reference: {_verdict(claim.holds(ref_rel))})"
            cells.append(f"{shown}) | {verdict}")
        lines.append(f"| {claim.text} | {claim.criterion} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def reference_table(name: str, studies: dict[str, dict[str, Study]]) -> str:
    """Markdown: the co-simulation's metrics of study ``name`` against the monolithic
    reference's, (co-sim - reference) / |reference| per preset and car."""
    labels = [f"`{p}` {SUSPENSIONS[c].label}" for p in PRESETS for c in CARS]
    lines = ["| metric | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for m in studies[next(iter(PRESETS))][name].scenario.metrics:
        cells = []
        for preset in PRESETS:
            for car in CARS:
                d = studies[preset][name].reference[car][m.name]
                cells.append(f"{(d['cosim'] - d['reference']) / abs(d['reference']) * 100:+.1f} %")
        lines.append(f"| {m.name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def metrics_table(name: str, studies: dict[str, dict[str, Study]]) -> str:
    """Markdown: every metric of study ``name``, both cars, the presets side by side."""
    labels = [SUSPENSIONS[c].label for c in CARS]
    head = "| metric | unit | " + " | ".join(
        f"`{p}`: {' | '.join(labels)} | HIS vs conv." for p in PRESETS) + " |"
    lines = [head, "|---|---|" + "---|" * ((len(CARS) + 1) * len(PRESETS))]
    for m in studies[next(iter(PRESETS))][name].scenario.metrics:
        cells = []
        for preset in PRESETS:
            v = studies[preset][name].values
            cells += [f"{v[c][m.name] * m.display_scale:.4g}" for c in CARS]
            cells.append(f"{(v['his'][m.name] / v['conventional'][m.name] - 1) * 100:+.1f} %")
        lines.append(f"| {m.name} | {m.display_unit} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def flipped(address: str, value, fmus: dict[str, Path]) -> list:
    """The other values of switch ``address`` than ``value``: a Boolean's opposite, a
    choice's other choices."""
    section, name = address.split(".", 1)
    declared = configuration.declarations(section, fmus)[name]
    return [not value] if declared.type is bool else [c for c in declared.choices if c != value]


def run(scenario: Scenario, car: str, sections: dict[str, dict]):
    """The recorded run of ``car`` on ``scenario`` with the FMU parameters ``sections``; a run
    whose coupling oscillates is a SimulationError, as on the command line."""
    result = run_scenario(scenario, car, tyre=sections.get("tyre"),
                          vehicle=sections.get("vehicle"),
                          suspension_parameters=sections.get(SUSPENSIONS[car].section))[0]
    if result.events_of(COUPLING_OSCILLATION):
        raise SimulationError("the coupling is unstable")
    return result


def switch_table(name: str, base: Study, fmus: dict[str, Path]) -> str:
    """Markdown: the relative change of every metric of study ``name`` for each switch
    flipped alone from the physical preset (``base``), per car that has the switch."""
    metric_list = base.scenario.metrics
    head = "| switch flipped | car | " + " | ".join(m.name for m in metric_list) + " |"
    lines = [head, "|---|---|" + "---|" * len(metric_list)]
    for address in SWITCHES:
        section, parameter = address.split(".", 1)
        for car in CARS:
            have = configuration.switches_in_effect(base.sections, car, fmus)
            if address not in have:
                continue
            for value in flipped(address, have[address], fmus):
                sections = {**base.sections, section: {**base.sections.get(section, {}),
                                                       parameter: value}}
                try:
                    values = metrics(run(base.scenario, car, sections), base.scenario)
                except SimulationError as exc:
                    lines.append(f"| `{address} = {value}` | {car} | run stopped: {exc} |")
                    continue
                cells = [f"{(values[m.name] / base.values[car][m.name] - 1) * 100:+.1f} %"
                         for m in metric_list]
                shown = json.dumps(value)
                lines.append(f"| `{address} = {shown}` | {SUSPENSIONS[car].label} | "
                             + " | ".join(cells) + " |")
                print(lines[-1], flush=True)
    return "\n".join(lines)


VARIANTS = [  # label, bump options, vehicle parameters
    ("default (L = 1.0 m, h = 0.08 m)", {}, {}),
    ("bump length 0.5 m", {"bump_length": 0.5}, {}),
    ("bump length 2.0 m", {"bump_length": 2.0}, {}),
    ("bump length 4.0 m", {"bump_length": 4.0}, {}),
    ("bump length 8.0 m", {"bump_length": 8.0}, {}),
    ("bump height 0.02 m", {"bump_height": 0.02}, {}),
    ("tyre damping 1000 N s/m", {}, {"tyre_damping": 1000.0}),
]
SHOWN = ("peak_bounce", "peak_roll_angle", "peak_roll_accel", "peak_pitch_angle")
STRUT = "vehicle.strut_displacement_"


def bump_sensitivity(fmus: dict[str, Path]) -> str:
    """Markdown: HIS / conventional ratio of the bump metrics for each variant and preset,
    whether an HIS chamber reaches the vapour pressure, the extreme chamber pressures and the
    largest strut travel of each car (beyond the stop clearance, 65 mm, the end stops act)."""
    head = "| variant | preset | " + " | ".join(f"{m} HIS/conv." for m in SHOWN) + \
           " | HIS at p_vap | chamber pressure min / max [MPa] | strut travel HIS / conv. [mm] |"
    lines = [head, "|" + "---|" * (len(SHOWN) + 5)]
    for label, options, vehicle in VARIANTS:
        scenario = bump(**options)
        for preset in PRESETS:
            base = configuration.Config().with_preset(preset).sections(fmus)
            sections = {**base, "vehicle": {**base.get("vehicle", {}), **vehicle}}
            try:
                runs = {car: run(scenario, car, sections) for car in CARS}
            except SimulationError as exc:
                lines.append(f"| {label} | {preset} | run stopped: {exc} |"
                             + " |" * (len(SHOWN) + 2))
                print(lines[-1], flush=True)
                continue
            values = {car: metrics(r, scenario) for car, r in runs.items()}
            his = runs["his"]
            pressures = [his[c] for c in his.columns
                         if c.startswith(("suspension.p_top", "suspension.p_bottom"))]
            p_min, p_max = min(p.min() for p in pressures), max(p.max() for p in pressures)
            at_vapour = "yes" if his.events_of(CAVITATION) else "no"
            travel = " / ".join(
                f"{max(np.abs(r[c]).max() for c in r.columns if c.startswith(STRUT)) * 1e3:.1f}"
                for r in runs.values())
            ratios = " | ".join(f"{values['his'][m] / values['conventional'][m]:.2f}"
                                for m in SHOWN)
            lines.append(f"| {label} | {preset} | {ratios} | {at_vapour} | "
                         f"{p_min / 1e6:.3f} / {p_max / 1e6:.2f} | {travel} |")
            print(lines[-1], flush=True)
    return "\n".join(lines)


HANDLING = FIGURES / "handling"      # the handling series' figures


def _series(command: str, fmus: dict[str, Path], *options: str,
            name: str | None = None) -> tuple[dict, float]:
    """Run the series ``command`` (both cars, through the command line, with ``options``)
    into a temporary folder, keep its figures in docs/figures/handling/; the summary of its
    result set ``name`` (default: the command's) and the wall time [s]."""
    import shutil
    import tempfile
    import time

    with tempfile.TemporaryDirectory() as tmp:
        started = time.perf_counter()
        if cli([command, *options, "--out", tmp]):
            raise SystemExit(f"{command} failed")
        wall = time.perf_counter() - started
        folder = Path(tmp) / (name or command)
        HANDLING.mkdir(parents=True, exist_ok=True)
        for png in folder.glob("*.png"):
            shutil.copyfile(png, HANDLING / png.name)
        return json.loads((folder / f"{name or command}_summary.json").read_text()), wall


def _first_failing(car: dict) -> dict | None:
    """The judged run of a car's FMVSS 126 series with the smallest amplitude that fails."""
    failing = [r for r in car["runs"] if r["status"] == "ok" and not r["passed"]]
    return min(failing, key=lambda r: r["multiple"]) if failing else None


def _passing(car: dict) -> str:
    """The largest multiple of A judged and passing below the first failing run."""
    fail = _first_failing(car)
    ok = [r["multiple"] for r in car["runs"] if r["status"] == "ok"
          and (fail is None or r["multiple"] < fail["multiple"])]
    return f"{max(ok):.2f} A" if ok else "none"


def _failing(car: dict) -> str:
    fail = _first_failing(car)
    return "none" if fail is None else (
        f"{fail['multiple']:.2f} A, {fail['direction']} first: YRR "
        f"{100 * fail['yaw_rate_ratio_1']:.1f} % at 1.00 s, "
        f"{100 * fail['yaw_rate_ratio_175']:.1f} % at 1.75 s")


def _judged(car: dict) -> list[dict]:
    return [r for r in car["runs"] if r["status"] == "ok"]


def _least_displacement(car: dict) -> str:
    least = min((r for r in _judged(car) if r["responsive"] is not None),
                key=lambda r: r["lateral_displacement"])
    return f"{least['lateral_displacement']:.2f} m (at {least['multiple']:.2f} A)"


FMVSS126_ROWS = (   # label, the cell of a car's summary
    ("A (the standard's slowly increasing steer, left and right)",
     lambda c: f"{np.degrees(c['A']):.1f} deg (" + ", ".join(
         f"{r['direction']} {np.degrees(r['handwheel_at_0_3g']):.2f}" for r in c["sis"]) + ")"),
    ("sine-with-dwell runs, both ways", lambda c: f"{len(c['runs'])} ({len(_judged(c))} judged)"),
    ("verdict", lambda c: c["verdict"]),
    ("largest amplitude below the first failure", _passing),
    ("first failing run", _failing),
    ("largest yaw-rate ratio at 1.00 s / at 1.75 s",
     lambda c: f"{100 * max(r['yaw_rate_ratio_1'] for r in _judged(c)):.1f} % / "
               f"{100 * max(r['yaw_rate_ratio_175'] for r in _judged(c)):.1f} %"),
    ("least lateral displacement from 5 A", _least_displacement),
)


def fmvss126_section(fmus: dict[str, Path]) -> str:
    """Markdown: FMVSS 126 for both cars side by side (:data:`FMVSS126_ROWS`); figures in
    docs/figures/handling/."""
    data, wall = _series("fmvss126", fmus)
    lines = [f"| FMVSS 126 | {' | '.join(SUSPENSIONS[s].label for s in CARS)} |",
             "|---|" + "---|" * len(CARS)]
    lines += [f"| {label} | " + " | ".join(cell(data["cars"][s]) for s in CARS) + " |"
              for label, cell in FMVSS126_ROWS]
    lines += ["", f"Lateral displacement limit {data['limits']['lateral_displacement']['value']} "
              f"m. `python -m cosim fmvss126`, both cars: {wall:.0f} s on the 2 cores (load "
              f"average {os.getloadavg()[0]:.1f} after it)."]
    return "\n".join(lines)


def _worst(car: dict, mph: float, key: str, worst) -> float:
    """``worst`` (min or max) of ``key`` over a car's judged fishhooks at ``mph``, both ways."""
    runs = [r[key] for r in car["runs"] if r["speed_mph"] == mph and r["status"] == "ok"]
    return worst(runs) if runs else float("nan")


def fishhook_series_section(fmus: dict[str, Path]) -> str:
    """Markdown: NHTSA's fishhook series for both cars side by side: A, the finding, and per
    entry speed the worst of both directions of the minimum RCF, the least side load and the
    largest side lift; figure in docs/figures/handling/."""
    data, wall = _series("fishhook_series", fmus)
    cars = [data["cars"][s] for s in CARS]
    lines = [f"| fishhook series | {' | '.join(SUSPENSIONS[s].label for s in CARS)} |",
             "|---|" + "---|" * len(CARS),
             "| A, amplitude 6.5 A | " + " | ".join(
                 f"{np.degrees(c['A']):.1f} deg, {6.5 * np.degrees(c['A']):.1f} deg"
                 for c in cars) + " |",
             "| finding | " + " | ".join(c["finding"] for c in cars) + " |"]
    lines += [f"| {mph:g} mph: min RCF [m2/s2], least side load [N], largest side lift [mm] | "
              + " | ".join(f"{_worst(c, mph, 'min_rcf', min):.3f}, "
                           f"{_worst(c, mph, 'least_side_load', min):.0f}, "
                           f"{1000 * _worst(c, mph, 'max_side_lift', max):.1f}" for c in cars)
              + " |" for mph in data["speeds_mph"]]
    lines += ["", f"`python -m cosim fishhook_series`, both cars: {wall:.0f} s on the 2 cores "
              f"(load average {os.getloadavg()[0]:.1f} after it)."]
    return "\n".join(lines)


def _gradient(car: dict, key: str) -> str:
    """A car's measured gradient ``key`` [deg/g] beside the linear model's, and their
    difference."""
    m, lin = car["measured"], car["linear_model"][key]["deg_per_g"]
    if m is None:
        return f"- (linear model {lin:.3f})"
    value = m[key]["deg_per_g"]
    return f"{value:.3f} (linear model {lin:.3f}, {(value / lin - 1) * 100:+.2f} %)"


def steady_state_section(fmus: dict[str, Path]) -> str:
    """Markdown: ISO 4138 for both cars side by side (:func:`steady_state_table`) from both
    methods run through the command line; figures in docs/figures/handling/."""
    radius, wall = _series("steady_state", fmus)
    ramp, wall_ramp = _series("steady_state", fmus, "--method", "ramp_steer",
                              name="steady_state_ramp")
    return steady_state_table(radius, ramp, wall, wall_ramp)


def steady_state_table(radius: dict, ramp: dict, wall: float, wall_ramp: float) -> str:
    """Markdown of the summaries of the constant-radius series ``radius`` and the slowly
    increasing steer ``ramp`` (their wall times [s]): the gradients in the linear range beside
    the linear model's, the highest steady a_y, the ramp's peak."""
    rows = []
    for label, data in (("constant radius 100 m", radius), ("constant speed 80 km/h", ramp)):
        cars = [data["cars"][s] for s in CARS]
        rows += [f"| {label}: {key} gradient [deg/g] | "
                 + " | ".join(_gradient(c, key) for c in cars) + " |"
                 for key in ("understeer", "roll", "sideslip")]
        top = "highest steady lateral acceleration" if data is radius else "peak lateral " \
            "acceleration of the ramp"
        rows.append(f"| {label}: {top} | " + " | ".join(
            f"{c['max_lateral_accel']['value']:.2f} m/s2 "
            f"({c['max_lateral_accel']['value'] / 9.80665:.3f} g)" for c in cars) + " |")
    judged = [sum(r["status"] == "ok" for r in radius["cars"][s]["runs"]) for s in CARS]
    rows.append("| constant radius: runs judged steady | " + " | ".join(
        f"{n} of {len(radius['cars'][s]['runs'])}" for n, s in zip(judged, CARS)) + " |")
    lines = [f"| ISO 4138 | {' | '.join(SUSPENSIONS[s].label for s in CARS)} |",
             "|---|" + "---|" * len(CARS), *rows, "",
             f"`python -m cosim steady_state`, both cars: {wall:.0f} s; `--method ramp_steer`: "
             f"{wall_ramp:.0f} s on the 2 cores (load average {os.getloadavg()[0]:.1f} after "
             "them)."]
    return "\n".join(lines)


def lane_change_section(fmus: dict[str, Path]) -> str:
    """Markdown: ISO 3888-2 for both cars side by side (:func:`lane_change_table`) from the
    command line's speed search; figures in docs/figures/handling/."""
    return lane_change_table(*_series("lane_change", fmus))


def lane_change_table(data: dict, wall: float) -> str:
    """Markdown of the lane change's summary ``data`` (its wall time [s]): the highest entry
    speed passed, the lowest failed, and the highest pass's peaks."""
    cars = [data["cars"][s] for s in CARS]

    def speed(value):
        return "-" if value is None else f"{value * 3.6:.1f} km/h"

    def best(car):
        return next((r for r in car["runs"] if r["run"] == car["decisive_run"]), None)

    shown = (("peak lateral acceleration [m/s2]", "peak_lateral_accel", 1.0),
             ("peak roll angle [deg]", "peak_roll_angle", 180.0 / np.pi),
             ("peak yaw rate [deg/s]", "peak_yaw_rate", 180.0 / np.pi),
             ("peak handwheel angle [deg]", "peak_steering_wheel_angle", 180.0 / np.pi),
             ("closest cone [mm]", "cone_intrusion", -1000.0),
             ("largest CG deviation from the centre line [mm]", "path_deviation", 1000.0),
             ("minimum RCF [m2/s2]", "min_rcf", 1.0))
    lines = [f"| ISO 3888-2 | {' | '.join(SUSPENSIONS[s].label for s in CARS)} |",
             "|---|" + "---|" * len(CARS),
             "| highest entry speed passed | " + " | ".join(
                 speed(c["highest_speed_passed"]["value"]) for c in cars) + " |",
             "| lowest entry speed failed above it | " + " | ".join(
                 speed(c["lowest_speed_failed"]["value"]) for c in cars) + " |",
             "| runs | " + " | ".join(str(len(c["runs"])) for c in cars) + " |"]
    lines += [f"| at the highest pass: {label} | " + " | ".join(
        f"{best(c)[key] * scale:.4g}" if best(c) else "-" for c in cars) + " |"
        for label, key, scale in shown]
    lines += ["", f"`python -m cosim lane_change`, both cars: {wall:.0f} s on the 2 cores "
              f"(load average {os.getloadavg()[0]:.1f} after it)."]
    return "\n".join(lines)


def limits_study(fmus: dict[str, Path]) -> str:
    """Markdown: the example optimiser study against a Sobol' sweep of the same file (run
    through the command line into a temporary folder): runs, feasibility, hypervolumes, the
    figure of both fronts, and every metric of each design of the found front against the
    baseline H2 design and the conventional car."""
    import tempfile

    from cosim import sweep
    from cosim.optimise import compare, load_optimiser, plot_fronts
    from cosim.sweep.study import metric_of

    example = Path(__file__).resolve().parents[1] / "cosim" / "sweep" / "example_optimise.toml"
    study = load_optimiser(example, fmus)
    with tempfile.TemporaryDirectory() as tmp:
        tables = {}
        for command, study_of in (("optimise", lambda: study),
                                  ("sweep", lambda: sweep.load_study(example, fmus))):
            out = Path(tmp) / command
            if cli([command, "--config", str(example), "--out", str(out), "--no-plots"]):
                raise SystemExit(f"{command} failed")
            tables[command] = sweep.Table(out / sweep.RESULTS, study_of()).read()
    found, sampled = tables["optimise"], tables["sweep"]
    (FIGURES / "limits").mkdir(parents=True, exist_ok=True)
    plot_fronts(study, found, sampled, FIGURES / "limits" / "fronts.png",
                labels=(f"optimiser ({study.algorithm})", f"{study.sampler} sweep"))
    comparison = compare(study, found, sampled)

    def counts(rows):
        designs = [r for r in rows if r["run"] not in sweep.REFERENCES]
        ok = [r for r in designs if r["status"] == sweep.OK]
        return (f"{len(designs)} designs: {len(ok)} ok ({sum(study.feasible(r) for r in ok)} "
                f"feasible), {len(designs) - len(ok)} failed")

    lines = [f"optimiser: {counts(found)}; sweep: {counts(sampled)}",
             f"constraints: {'; '.join(c.text() for c in study.constraints)}",
             comparison.text(), ""]
    by_run = {r["run"]: r for r in found}
    base, conv = by_run["his_baseline"], by_run["conventional"]
    shown = list(study.metrics)
    head = "| design | " + " | ".join(f"{m} [{metric_of(m).display_unit}]" for m in shown)
    lines += [head + " |", "|---|" + "---|" * len(shown)]

    def cell(r, m):
        value = r[m] * metric_of(m).display_scale
        change = "" if r is base else f" ({r[m] / base[m] - 1:+.0%})"
        return f"{value:.4g}{change}"

    sign = {a: -1.0 if sweep.larger_is_better(a) else 1.0 for a in (study.handling, study.ride)}
    ok = [r for r in found if r["run"] not in sweep.REFERENCES and r["status"] == sweep.OK
          and study.feasible(r)]
    front = [ok[k] for k in sweep.pareto_front([(sign[study.handling] * r[study.handling],
                                                 sign[study.ride] * r[study.ride])
                                                for r in ok])]
    for label, r in (("baseline H2", base), ("conventional", conv),
                     *((f"front {r['run']}", r) for r in front)):
        lines.append(f"| {label} | " + " | ".join(cell(r, m) for m in shown) + " |")
    lines += ["", "front designs' settings:"]
    lines += [f"- {r['run']}: {study.parameters_text(r)}" for r in front]
    return "\n".join(lines)


RIDE_CLASSES = ("A", "B", "C", "D")
RIDE_SPEEDS = (50.0, 100.0)                 # km/h
RIDE_SHOWN = ("rms_bounce_accel_wk", "vibration_total", "rms_roll_accel_we",
              "rms_pitch_accel_we", "vdv_bounce", "dynamic_tyre_load", "rms_strut_travel",
              "stroke_use")


def ride_study(fmus: dict[str, Path]) -> str:
    """Markdown: both cars on the ISO 8608 classes :data:`RIDE_CLASSES` at the speeds
    :data:`RIDE_SPEEDS`, the random_road scenario's defaults otherwise (500 m, seed 1): the
    ride metrics :data:`RIDE_SHOWN` per car and the HIS's relative difference, and whether an
    HIS chamber reached the vapour pressure (``python docs/generate.py ride`` runs it alone)."""
    from cosim.scenarios import random_road

    road = SCENARIO_TYPES["random_road"]
    master = road.master_settings()          # its measured fixed step (cosim/scenarios.py)
    shown = [next(m for m in road.metrics if m.name == n) for n in RIDE_SHOWN]
    head = "| class | speed | " + " | ".join(f"{m.name} [{m.display_unit}] HIS / conv." for m in
                                              shown) + " | HIS at p_vap |"
    lines = [head, "|---|---|" + "---|" * (len(shown) + 1)]
    for speed in RIDE_SPEEDS:
        for road_class in RIDE_CLASSES:
            scenario = random_road(forward_speed=speed / 3.6, road_class=road_class)
            values, cavitated = {}, "-"
            try:
                for car in CARS:
                    result = run_scenario(scenario, car, master)[0]
                    if result.events_of(COUPLING_OSCILLATION):
                        raise SimulationError("the coupling is unstable")
                    values[car] = metrics(result, scenario)
                    if car == "his":
                        cavitated = "yes" if result.events_of(CAVITATION) else "no"
            except (SimulationError, ValueError) as exc:
                lines.append(f"| {road_class} | {speed:g} km/h | run stopped ({car}): "
                             f"{' '.join(str(exc).split())} |")
                print(lines[-1], flush=True)
                continue
            cells = [f"{values['his'][m.name] * m.display_scale:.3g} / "
                     f"{values['conventional'][m.name] * m.display_scale:.3g} "
                     f"({(values['his'][m.name] / values['conventional'][m.name] - 1):+.0%})"
                     for m in shown]
            lines.append(f"| {road_class} | {speed:g} km/h | " + " | ".join(cells)
                         + f" | {cavitated} |")
            print(lines[-1], flush=True)
    return "\n".join(lines)


def main() -> int:
    if sys.argv[1:] == ["limits"]:
        print(limits_study(build_all()))
        return 0
    if sys.argv[1:] == ["ride"]:
        print(ride_study(build_all()))
        return 0
    if sys.argv[1:] == ["handling"]:
        fmus = build_all()
        print("\n\n".join(["## FMVSS 126", fmvss126_section(fmus),
                            "## NHTSA fishhook series", fishhook_series_section(fmus),
                            "## ISO 4138 steady state", steady_state_section(fmus),
                            "## ISO 3888-2 lane change", lane_change_section(fmus)]))
        return 0
    fmus = build_all()
    studies = run_studies(fmus)
    tables = []
    for name in STUDIES:
        tables += [f"## {name}: metrics", metrics_table(name, studies),
                   f"## {name}: the paper's claims", claims_table(name, studies)]
        if name in WITH_REFERENCE:
            tables += [f"## {name}: co-simulation against the monolithic reference",
                       reference_table(name, studies)]
    for name in STUDIES:
        print(f"\n## {name}: switches flipped from the physical preset", flush=True)
        tables += [f"## {name}: switches flipped from the physical preset",
                   switch_table(name, studies["physical"][name], fmus)]
    print("\n## bump sensitivity", flush=True)
    tables += ["## bump sensitivity", bump_sensitivity(fmus)]
    print("\n## limits study", flush=True)
    tables += ["## limits study", limits_study(fmus)]
    print("\n## handling series", flush=True)
    tables += ["## FMVSS 126", fmvss126_section(fmus),
               "## NHTSA fishhook series", fishhook_series_section(fmus),
               "## ISO 4138 steady state", steady_state_section(fmus),
               "## ISO 3888-2 lane change", lane_change_section(fmus)]
    print("\n## ride on ISO 8608 roads", flush=True)
    tables += ["## ride on ISO 8608 roads", ride_study(fmus)]
    print("\n" + "\n\n".join(tables))
    return 0


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main())
