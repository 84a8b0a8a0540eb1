"""The command line: ``python -m cosim fishhook|bump|build``."""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from cosim.build import DEFAULT_BUILD_DIR, build_all
from cosim.master import SimulationError
from cosim.results import format_summary, metrics, write_csv
from cosim.run import DEFAULT_STEP, run_scenario
from cosim.scenarios import SCENARIOS
from cosim.system import SUSPENSIONS


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return value


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Show defaults, except where there is none to show."""

    def _get_help_string(self, action):
        if action.default is None:
            return action.help
        return super()._get_help_string(action)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m cosim",
        description="Co-simulate a 9-DOF car with Magic Formula tyres and an HIS or "
                    "conventional suspension, all as FMI 2.0 FMUs.",
        formatter_class=_HelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    build = sub.add_parser("build", help="build every FMU into build/fmus (only stale ones)",
                           formatter_class=_HelpFormatter)
    build.add_argument("--force", action="store_true", help="rebuild even if up to date")
    build.add_argument("--build-dir", type=Path, default=DEFAULT_BUILD_DIR,
                       help="where the .fmu files go")
    for name, factory in SCENARIOS.items():
        p = sub.add_parser(name, help=(factory.__doc__ or "").splitlines()[0],
                           formatter_class=_HelpFormatter)
        p.add_argument("--suspension", choices=sorted(SUSPENSIONS), default="conventional",
                       help="suspension fitted to the car")
        p.add_argument("--out", type=Path, default=Path("results"),
                       help="folder for the results (CSV of every output)")
        p.add_argument("--step", type=_positive, default=DEFAULT_STEP,
                       help="communication step [s]")
        p.add_argument("--stop-time", type=_positive, default=None,
                       help="end of the run [s] (default: the scenario's own)")
        p.add_argument("--tir", default=None,
                       help="Magic Formula .tir file for all four tyres (default: shipped file)")
        p.add_argument("--build-dir", type=Path, default=DEFAULT_BUILD_DIR,
                       help="where the .fmu files are built and cached")
    return parser


def _run(args) -> int:
    scenario = SCENARIOS[args.command](stop_time=args.stop_time)
    if args.tir is not None and not Path(args.tir).is_file():
        raise ValueError(f"--tir {args.tir}: no such file")
    result, log = run_scenario(scenario, args.suspension, step=args.step, tir_file=args.tir,
                               build_dir=args.build_dir)
    for record in log:
        if record.status == "warning":
            print(f"warning: {record.instance}: {record.message}", file=sys.stderr)
    csv = args.out / f"{scenario.name}_{args.suspension}.csv"
    write_csv(result, csv)
    print(format_summary(metrics(result, scenario), scenario, args.suspension))
    print(f"wrote {csv}")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "build":
            for name, path in build_all(args.build_dir, force=args.force).items():
                print(f"{name}: {path}")
            return 0
        return _run(args)
    except (SimulationError, ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
