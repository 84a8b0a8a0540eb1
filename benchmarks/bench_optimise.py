"""The optimiser's wall time: the example optimiser study (cosim/sweep/example_optimise.toml:
a 5 s fishhook and 100 m of class C road per design) with 200 evaluations on the embedded
cluster, as `python -m cosim optimise --config ... --workers N` runs it (the issue asks for at
most 15 min on the 2-core machine).

    python benchmarks/bench_optimise.py                     # 200 evaluations, 2 workers
    python benchmarks/bench_optimise.py --points 64 --workers 1

Prints the wall time of the whole study (cluster start, the reference cars, every batch, the
summary), the runs' mean wall and CPU time, how busy the workers were (the sum of the runs'
wall times over workers x study wall time: the batches' ends idle a worker), the time optuna
took to propose and be told (in this process, between the batches), and the load average
before and after: other jobs on the machine slow the runs down; the CPU time hardly depends on
them, and the runs' CPU time over the workers bounds the study's wall time on a quiet machine.
"""
import argparse
import os
import statistics
import tempfile
import time
from importlib.resources import files
from pathlib import Path

from cosim.build import DEFAULT_BUILD_DIR, build_all
from cosim.optimise import Search, load_optimiser, optimise
from cosim.sweep import run_point


def timed(run, study, build_dir=DEFAULT_BUILD_DIR):
    """run_point, plus the run's CPU time in ``cpu_time``."""
    c0 = time.process_time()
    row = run_point(run, study, build_dir)
    return {**row, "cpu_time": time.process_time() - c0}


class TimedSearch(Search):
    """The search, with the time its proposals and tells take."""

    spent = 0.0

    def ask(self, ids):
        t0 = time.perf_counter()
        try:
            return super().ask(ids)
        finally:
            TimedSearch.spent += time.perf_counter() - t0

    def tell(self, proposals, rows):
        t0 = time.perf_counter()
        try:
            return super().tell(proposals, rows)
        finally:
            TimedSearch.spent += time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=200, help="designs evaluated")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    fmus = build_all(DEFAULT_BUILD_DIR)
    text = files("cosim.sweep").joinpath("example_optimise.toml").read_text()
    text = text.replace("points = 64 ", f"points = {args.points} ", 1)
    import cosim.optimise.search as search

    search.Search = TimedSearch
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench_optimise.toml"
        path.write_text(text)
        study = load_optimiser(path, fmus)
        assert study.points == args.points
        print(f"{study.points} evaluations ({study.algorithm}, batches of {study.batch}) + "
              f"{len(study.runs()) - study.points} reference cars, {args.workers} workers; "
              f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
        t0 = time.perf_counter()
        outcome = optimise(study, Path(tmp) / "out", workers=args.workers, summary=True,
                           plot=False, runner=timed)
        wall = time.perf_counter() - t0
    rows = outcome.rows
    times = [r["wall_time"] for r in rows if r["wall_time"] is not None]
    cpu = [r["cpu_time"] for r in rows if "cpu_time" in r]
    ok = sum(r["status"] == "ok" for r in rows)
    print(f"study wall time {wall:.1f} s ({wall / 60:.2f} min) for {len(rows)} runs: {ok} ok, "
          f"{len(rows) - ok} failed or lost")
    print(f"per run {statistics.mean(times):.2f} s wall (median {statistics.median(times):.2f}, "
          f"max {max(times):.2f}), {statistics.mean(cpu):.2f} s CPU; workers busy "
          f"{sum(times) / (args.workers * wall):.0%}; the runs' CPU time over the workers "
          f"{sum(cpu) / args.workers:.1f} s")
    print(f"optuna: {TimedSearch.spent:.2f} s proposing and being told")
    print(f"load average at the end: {', '.join(f'{v:.2f}' for v in os.getloadavg())} "
          "(1, 5, 15 min)")


if __name__ == "__main__":
    main()
