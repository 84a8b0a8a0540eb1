"""Wall time and real-time factor of whole command-line runs (FMUs built beforehand).

    python benchmarks/bench_cli.py                     # the three standard runs, best of 5
    python benchmarks/bench_cli.py bump his 5          # one scenario and suspension, 5 repeats
    python benchmarks/bench_cli.py fishhook his 3 --reference   # extra CLI options pass through

Each run is ``python -m cosim <scenario> --suspension <s> --no-plots`` in a fresh process, so
the time includes interpreter start-up, imports and FMU loading; the best of the repeats is
reported (the others measure the machine's noise).
"""
import subprocess
import sys
import tempfile
import time

from cosim.build import build_all
from cosim.scenarios import SCENARIO_TYPES

STANDARD = (("fishhook", "his"), ("fishhook", "conventional"), ("bump", "his"))


def bench(scenario: str, suspension: str, repeats: int, extra: list[str]) -> None:
    simulated = SCENARIO_TYPES[scenario].build().stop_time
    walls = []
    with tempfile.TemporaryDirectory() as out:
        for _ in range(repeats):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "cosim", scenario, "--suspension", suspension,
                            "--no-plots", "--force", "--out", out, *extra], check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            walls.append(time.perf_counter() - t0)
    best = min(walls)
    print(f"{scenario:9s} {suspension:12s} {' '.join(extra):12s} wall {best:6.2f} s "
          f"(best of {repeats}, worst {max(walls):.2f} s)  simulated {simulated:.2f} s  "
          f"real-time factor {simulated / best:5.2f}  paper/this: "
          f"{(3600 if scenario == 'fishhook' else 1200) / best:.0f}x", flush=True)


def main(argv):
    build_all()
    if len(argv) > 2:
        bench(argv[1], argv[2], int(argv[3]) if len(argv) > 3 else 3, argv[4:])
    else:
        for scenario, suspension in STANDARD:
            bench(scenario, suspension, 5, [])


if __name__ == "__main__":
    main(sys.argv)
