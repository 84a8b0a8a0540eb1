"""Wall time and real-time factor of the monolithic reference solver (cosim/reference.py).

    python benchmarks/bench_reference.py            # HIS fishhook, conventional fishhook, HIS bump
    python benchmarks/bench_reference.py 3          # best of 3 runs each
"""
import sys
import time

from cosim.reference import reference_run
from cosim.scenarios import bump, fishhook

CASES = (("fishhook", fishhook, "his"), ("fishhook", fishhook, "conventional"),
         ("bump", bump, "his"))


def main(argv):
    repeats = int(argv[1]) if len(argv) > 1 else 1
    for name, factory, suspension in CASES:
        scenario = factory()
        walls = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            reference_run(scenario, suspension)
            walls.append(time.perf_counter() - t0)
        best = min(walls)
        print(f"reference {name} {suspension}: wall {best:.2f} s (best of {repeats}), simulated "
              f"{scenario.stop_time:.2f} s, real-time factor {scenario.stop_time / best:.2f}")


if __name__ == "__main__":
    main(sys.argv)
