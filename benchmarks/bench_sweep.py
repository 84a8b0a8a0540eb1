"""Design studies on Dask: speed-up of a 32-run study on 1 against 2 worker processes, and the
per-run overhead of the Dask path against a plain loop of the same runs in this process.

    python benchmarks/bench_sweep.py                  # 32 runs of a 1.0 s fishhook (HIS)
    python benchmarks/bench_sweep.py --runs 16 --stop-time 2.0

Each study runs on a LocalCluster started beforehand and tuned as the embedded one (its
start-up is timed separately): once "cold" (fresh worker processes: the first run in each
loads the FMUs), then "warm" on the same workers, best of two. The plain loop runs in this
process after one untimed warm-up run, best of two. Per run, the wall and the CPU time of the
run itself are recorded (the CPU time hardly depends on other processes on the machine);
"busy" is the sum of the runs' wall times over (workers x study wall time), how well Dask keeps
the workers fed. Other processes spoil the speed-up: the load average is printed.
"""
import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import dask
from distributed import LocalCluster

from cosim import sweep
from cosim.build import DEFAULT_BUILD_DIR, build_all

STUDY = """
[study]
name = "bench"
scenarios = ["fishhook"]
sampler = "lhs"
points = {runs}
seed = 1
references = false
metrics = ["fishhook.peak_roll_angle", "fishhook.min_rcf"]
[parameters]
hydraulics.precharge_pressure = {{ low = 3.0e5, high = 1.2e6 }}
hydraulics.R_VA = {{ low = 1.0e9, high = 1.0e10, log = true }}
[scenario.fishhook]
start_time = 0.1
stop_time = {stop_time}
"""


def timed(run, study, build_dir=DEFAULT_BUILD_DIR):
    """run_point, plus the run's CPU time in ``cpu_time``."""
    c0 = time.process_time()
    row = sweep.run_point(run, study, build_dir)
    assert row["status"] == sweep.OK, row["error"]
    return {**row, "cpu_time": time.process_time() - c0}


def _loop(study) -> tuple[float, list[dict]]:
    t0 = time.perf_counter()
    rows = [timed(run, study) for run in study.runs()]
    return time.perf_counter() - t0, rows


def _dask(study, scheduler: str, out: Path) -> tuple[float, list[dict]]:
    t0 = time.perf_counter()
    outcome = sweep.run_study(study, out, scheduler=scheduler, runner=timed)
    return time.perf_counter() - t0, outcome.rows


def _line(label: str, wall: float, rows: list[dict], workers: int) -> str:
    per_wall = statistics.mean(r["wall_time"] for r in rows) * 1e3
    per_cpu = statistics.mean(r["cpu_time"] for r in rows) * 1e3
    busy = sum(r["wall_time"] for r in rows) / (workers * wall)
    return (f"{label:<22} {wall:6.2f} s   per run {per_wall:4.0f} ms wall, {per_cpu:4.0f} ms CPU"
            f"   busy {busy:4.0%}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=32)
    parser.add_argument("--stop-time", type=float, default=1.0, help="fishhook length [s]")
    args = parser.parse_args()
    fmus = build_all(DEFAULT_BUILD_DIR)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        path = tmp / "bench.toml"
        path.write_text(STUDY.format(runs=args.runs, stop_time=args.stop_time))
        study = sweep.load_study(path, fmus)
        print(f"{args.runs} runs of a {args.stop_time:g} s HIS fishhook; load average "
              f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
        timed(study.runs()[0], study)                    # load the FMUs in this process
        loop = min((_loop(study) for _ in range(2)), key=lambda x: x[0])
        print(_line("plain loop", *loop, 1))
        warm = {}
        for workers in (1, 2):
            t0 = time.perf_counter()
            with dask.config.set(sweep.WORKER_TUNING), \
                    LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                 dashboard_address=None) as cluster:
                print(f"Dask, {workers} worker(s): cluster start-up "
                      f"{time.perf_counter() - t0:.2f} s")
                address = cluster.scheduler_address
                print(_line("  cold", *_dask(study, address, tmp / f"{workers}c"), workers))
                warm[workers] = min((_dask(study, address, tmp / f"{workers}w{k}")
                                     for k in range(2)), key=lambda x: x[0])
                print(_line("  warm", *warm[workers], workers))
        print(f"speed-up, 2 against 1 worker (warm): {warm[1][0] / warm[2][0]:.2f}")
        print(f"Dask overhead per run, 1 worker against the loop: "
              f"{(warm[1][0] - loop[0]) / args.runs * 1e3:+.0f} ms")
        print(f"load average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
