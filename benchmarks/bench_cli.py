"""Wall time and real-time factor of whole command-line runs (FMU build cached beforehand).

    python benchmarks/bench_cli.py                 # fishhook, conventional
    python benchmarks/bench_cli.py bump his        # any scenario and suspension
"""
import subprocess
import sys
import tempfile
import time

from cosim.build import build_all
from cosim.scenarios import SCENARIOS


def main(argv):
    scenario = argv[1] if len(argv) > 1 else "fishhook"
    suspension = argv[2] if len(argv) > 2 else "conventional"
    repeats = int(argv[3]) if len(argv) > 3 else 3
    build_all()
    simulated = SCENARIOS[scenario]().stop_time
    walls = []
    with tempfile.TemporaryDirectory() as out:
        for _ in range(repeats):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "cosim", scenario, "--suspension", suspension,
                            "--out", out], check=True, stdout=subprocess.DEVNULL)
            walls.append(time.perf_counter() - t0)
    best = min(walls)
    print(f"{scenario} {suspension}: wall {best:.2f} s (best of {repeats}), simulated "
          f"{simulated:.2f} s, real-time factor {simulated / best:.1f}")


if __name__ == "__main__":
    main(sys.argv)
