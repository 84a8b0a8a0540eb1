"""Wall time of a 60 s random-road run of one car (the target: at most 20 s), the whole command
line (``python -m cosim random_road --suspension <car> --stop-time 60 --no-plots``) and the
co-simulation alone in this process, with the scenario's default master (the fixed 2 ms
step) and the finer fixed 1 ms step; best of ``--repeat`` (the shared machine's speed varies
from minute to minute). The FMUs are built first and not timed.

    python benchmarks/bench_random_road.py [--repeat 3] [--car his] [--master fixed]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

from cosim.build import build_all
from cosim.run import run_scenario
from cosim.scenarios import SCENARIO_TYPES, random_road
from cosim.settings import MasterSettings

STOP = 60.0                    # s simulated
LENGTH = 1200.0                # m of road: more than 60 s at the default 72 km/h covers
MASTERS = (("default master", None), ("fixed 1 ms", 1e-3))   # label, fixed step (None: the
#                                                             scenario's default: fixed 2 ms)


def command(car: str, step: float | None, out: str) -> float:
    """Wall time [s] of one whole command-line run."""
    args = [sys.executable, "-m", "cosim", "random_road", "--suspension", car, "--stop-time",
            str(STOP), "--road-length", str(LENGTH), "--no-plots", "--out", out, "--force"]
    if step is not None:
        args += ["--step", str(step)]
    started = time.perf_counter()
    subprocess.run(args, check=True, capture_output=True)
    return time.perf_counter() - started


def in_process(car: str, master: MasterSettings) -> tuple[float, float, dict]:
    """Wall and CPU time [s] of the co-simulation alone, and the master's account of it."""
    scenario = random_road(stop_time=STOP, road_length=LENGTH)
    wall, cpu = time.perf_counter(), time.process_time()
    result, _ = run_scenario(scenario, car, master)
    return time.perf_counter() - wall, time.process_time() - cpu, result.stepping


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--car", choices=("his", "conventional", "both"), default="both")
    parser.add_argument("--master", choices=("default", "fixed", "both"), default="both",
                        help="the master's default settings, a fixed 1 ms step, or both")
    args = parser.parse_args()
    masters = [m for m in MASTERS if args.master in ("both", m[0].split()[0])]
    build_all()
    cars = ("his", "conventional") if args.car == "both" else (args.car,)
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; {STOP:g} s "
          "simulated per run, best (worst) of each")
    with tempfile.TemporaryDirectory() as out:
        for car in cars:
            for label, step in masters:
                master = SCENARIO_TYPES["random_road"].master_settings({"step": step})
                runs = [in_process(car, master) for _ in range(args.repeat)]
                walls = [command(car, step, out) for _ in range(args.repeat)]
                wall, cpu, stepping = min(runs, key=lambda r: r[0])
                print(f"{car:<12} {label:<15} ({stepping.get('mode')}, "
                      f"{stepping.get('accepted')} steps): command {min(walls):6.2f} s "
                      f"({max(walls):.2f}); co-simulation {wall:6.2f} s wall, {cpu:6.2f} s CPU "
                      f"({max(r[0] for r in runs):.2f})", flush=True)


if __name__ == "__main__":
    main()
