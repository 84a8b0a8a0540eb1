"""``python -m cosim frequency_response``: the transmissibility of both cars, linearised, and
with ``--check`` co-simulated on random roads and compared at the mode peaks.

Writes the result set ``<out>/frequency_response/``: ``frequency_response.csv`` (frequency, and
per car, input and output the gain and the phase), ``frequency_response_summary.json`` (the
settings, the mode peaks, the check) and a Bode figure per (input, output) pair with both cars
on one axes (:data:`cosim.ride.frequency_response.PAIRS`).
"""
from __future__ import annotations

import argparse
import datetime
import io
import json
import sys
from importlib.metadata import version
from pathlib import Path

import numpy as np

from cosim import config as configuration
from cosim.build import DEFAULT_BUILD_DIR, build_all
from cosim.outputs import ResultSet
from cosim.presets import PRESETS
from cosim.results import atomic_write
from cosim.ride.frequency_response import (
    INPUTS,
    OUTPUTS,
    PAIRS,
    check_scenario,
    compare,
    estimate,
    linear_car,
    peaks,
)
from cosim.scenarios import SCENARIO_TYPES
from cosim.system import SUSPENSIONS
from fmus.manoeuvre.roads import CLASSES

NAME = "frequency_response"
FREQUENCIES = np.geomspace(0.2, 30.0, 600)    # Hz: the linear curves
CHECK_LENGTH = 500.0                          # m of random road per check run (lines 0.04 Hz apart)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``python -m cosim frequency_response``."""
    parser.add_argument("--suspension", choices=sorted(SUSPENSIONS), default=None,
                        help="only this car (default: both, on one axes)")
    parser.add_argument("--speed", type=float, default=20.0,
                        help="forward speed [m/s]: the rear wheels' delay and the tyres")
    parser.add_argument("--check", action="store_true",
                        help="also co-simulate each input on a random road (three runs per "
                             "car) and compare the transmissibility at the mode peaks")
    parser.add_argument("--road-class", choices=tuple(CLASSES), default="A",
                        help="ISO 8608 class of the check's roads (small: nearly linear)")
    parser.add_argument("--road-length", type=float, default=CHECK_LENGTH,
                        help="length of each check road [m]")
    parser.add_argument("--step", type=float, default=None,
                        help="fixed communication step of the check runs [s] (default: the random "
                             "road's, under the configuration's master settings)")
    parser.add_argument("--config", type=Path, default=None,
                        help="TOML file with vehicle, tyre, damper, hydraulics and master "
                             "settings")
    parser.add_argument("--preset", default=None, choices=tuple(PRESETS),
                        help="the modelling switches set together (docs/scenarios.md)")
    parser.add_argument("--out", default="results", help="the files go to OUT/frequency_response/")
    parser.add_argument("--force", action="store_true", help="replace an existing result set")
    parser.add_argument("--no-plots", action="store_true", help="skip the Bode figures")
    parser.add_argument("--build-dir", type=Path, default=DEFAULT_BUILD_DIR,
                        help="where the FMUs are built and cached")


def main(args: argparse.Namespace) -> int:
    """Run ``python -m cosim frequency_response`` with the parsed ``args``; exit status 0.
    Bad options are one-line ValueErrors before anything is computed."""
    if not (args.speed > 0.0 and np.isfinite(args.speed)):
        raise ValueError(f"--speed {args.speed!r} must be a positive number [m/s]")
    cars = [args.suspension] if args.suspension else list(SUSPENSIONS)
    with ResultSet(args.out, NAME, force=args.force) as result_set:
        fmus = build_all(args.build_dir) if (args.config or args.check) else {}
        cfg = (configuration.load(args.config, fmus) if args.config
               else configuration.Config()).with_preset(args.preset)
        sections = cfg.sections(fmus) if fmus else {}
        vehicle = {**sections.get("vehicle", {}), "forward_speed": args.speed}
        models = {car: linear_car(car, vehicle, sections.get("tyre"),
                                  sections.get(SUSPENSIONS[car].section)) for car in cars}
        curves = {car: {i: m.transmissibility(i, FREQUENCIES) for i in INPUTS}
                  for car, m in models.items()}
        checks = _check(args, cfg, sections, models) if args.check else {}
        staging = result_set.staging
        _write_csv(staging / f"{NAME}.csv", curves)
        summary = _summary(args, cfg, curves, checks)
        atomic_write(staging / f"{NAME}_summary.json",
                     lambda fh: fh.write(json.dumps(summary, indent=2) + "\n"))
        if not args.no_plots:
            for road_input, output in PAIRS:
                _bode(staging / f"{NAME}_{road_input}_{output}.png", road_input, output,
                      curves, checks)
        folder = result_set.commit()
    print(_table(summary))
    print(f"results in {folder}/")
    return 0


def _check(args, cfg, sections, models) -> dict:
    """Per car and input: the co-simulated estimate of every output and the peak comparison
    of the pairs (a random road whose right track follows the input)."""
    from cosim.run import run_scenario

    master = SCENARIO_TYPES["random_road"].master_settings(cfg.master_table, {"step": args.step})
    vehicle = {**sections.get("vehicle", {}), "forward_speed": args.speed}
    out = {}
    for car, model in models.items():
        for road_input in INPUTS:
            scenario = check_scenario(road_input, vehicle, road_class=args.road_class,
                                      road_length=args.road_length)
            print(f"{NAME}: {car} on a class {args.road_class} {road_input} road "
                  f"({scenario.stop_time:.0f} s simulated)", file=sys.stderr)
            result, _ = run_scenario(
                scenario, car, master, tyre=sections.get("tyre"), vehicle=sections.get("vehicle"),
                suspension_parameters=sections.get(SUSPENSIONS[car].section),
                build_dir=args.build_dir)
            entry = {}
            for output in OUTPUTS:
                f, h = estimate(result, scenario, output)
                entry[output] = {"frequency": f, "estimate": h,
                                 "peaks": compare(model, road_input, output, f, h)
                                 if (road_input, output) in PAIRS else []}
            out.setdefault(car, {})[road_input] = entry
    return out


def _write_csv(path: Path, curves: dict) -> None:
    names, columns = ["frequency"], [FREQUENCIES]
    for car, by_input in curves.items():
        for road_input, by_output in by_input.items():
            for output, t in by_output.items():
                names += [f"{car}.{road_input}.{output}.gain",
                          f"{car}.{road_input}.{output}.phase_deg"]
                columns += [np.abs(t), np.degrees(np.angle(t))]
    table = np.column_stack(columns)
    atomic_write(path, lambda fh: np.savetxt(fh, table, delimiter=",", header=",".join(names),
                                             comments="", fmt="%.10g"))


def _summary(args, cfg, curves, checks) -> dict:
    peak_list = {}
    for car, by_input in curves.items():
        for road_input, output in PAIRS:
            gain = np.abs(by_input[road_input][output])
            peak_list.setdefault(car, {})[f"{road_input}.{output}"] = [
                {"frequency": float(FREQUENCIES[k]), "gain": float(gain[k])}
                for k in peaks(FREQUENCIES, gain)]
    check = {}
    for car, by_input in checks.items():
        for road_input, entry in by_input.items():
            for output, est in entry.items():
                if est["peaks"]:
                    check.setdefault(car, {})[f"{road_input}.{output}"] = [
                        {"frequency": c.frequency, "linear": c.linear, "cosim": c.cosim,
                         "difference": c.difference} for c in est["peaks"]]
    return {
        "scenario": NAME, "package": "his-cosim", "package_version": version("his-cosim"),
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "settings": {"speed": args.speed, "config_file": cfg.source, "preset": cfg.preset,
                     "check": args.check, "road_class": args.road_class,
                     "road_length": args.road_length, "step": args.step},
        "units": {o: u for o, (_, _, u) in OUTPUTS.items()},
        "peaks": peak_list, "check": check}


def _table(summary: dict) -> str:
    lines = [f"{NAME}: mode peaks of the transmissibility (acceleration over the road's at fl; "
             "bounce [1], roll and pitch [rad/m])"]
    for car, pairs in summary["peaks"].items():
        for pair, found in pairs.items():
            shown = ", ".join(f"{p['frequency']:.2f} Hz: {p['gain']:.3f}" for p in found)
            lines.append(f"  {SUSPENSIONS[car].label:<13} {pair:<18} {shown}")
    if summary["check"]:
        lines.append("co-simulated (a periodic random road: cross over auto spectrum) against "
                     "linearised at the peaks:")
        for car, pairs in summary["check"].items():
            for pair, found in pairs.items():
                shown = ", ".join(f"{p['frequency']:.2f} Hz: {p['cosim']:.3f} vs "
                                  f"{p['linear']:.3f} ({p['difference'] * 100:+.1f} %)"
                                  for p in found)
                lines.append(f"  {SUSPENSIONS[car].label:<13} {pair:<18} {shown}")
    return "\n".join(lines)


def _bode(path: Path, road_input: str, output: str, curves: dict, checks: dict) -> None:
    """Magnitude and phase of one pair, every car on one axes; the check's estimates as
    dots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (mag, phase) = plt.subplots(2, 1, figsize=(7.0, 5.6), sharex=True,
                                        layout="constrained")
    for car, by_input in curves.items():
        style = {"color": SUSPENSIONS[car].color, "label": SUSPENSIONS[car].label}
        t = by_input[road_input][output]
        mag.loglog(FREQUENCIES, np.abs(t), lw=1.5, zorder=3, **style)
        phase.semilogx(FREQUENCIES, np.degrees(np.angle(t)), lw=1.5, zorder=3, **style)
        if car in checks:
            est = checks[car][road_input][output]
            f, h = est["frequency"], est["estimate"]
            # about 40 dots a decade: the estimate has a value on every line of the road
            marks = np.unique(np.searchsorted(f, np.geomspace(FREQUENCIES[0], FREQUENCIES[-1],
                                                              90)))
            f, h = f[marks[marks < len(f)]], h[marks[marks < len(f)]]
            dots = {"ls": "none", "marker": "o", "ms": 3.5, "mfc": "none",
                    "color": style["color"]}
            mag.loglog(f, np.abs(h), label=f"{style['label']} (co-simulated)", **dots)
            phase.semilogx(f, np.degrees(np.angle(h)), **dots)
    unit = OUTPUTS[output][2]
    mag.set_ylabel(f"|{output} acc. / road acc.| [{unit}]")
    phase.set_ylabel("phase [deg]")
    phase.set_xlabel("frequency [Hz]")
    mag.set_title(f"transmissibility: {output} from the {road_input.replace('_', '-')} road")
    for ax in (mag, phase):
        ax.grid(True, which="both", alpha=0.3)
    mag.legend(fontsize="small")
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110)
    plt.close(figure)
    atomic_write(path, lambda fh: fh.write(buffer.getvalue()), binary=True)
