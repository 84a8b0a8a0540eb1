"""Results on disk: the time-series CSV and the metric summary, written atomically."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from cosim.master import Result
from cosim.scenarios import Scenario


def atomic_write(path: Path, write) -> None:
    """Call ``write(file)`` on a temporary file beside ``path``, then rename it into place, so
    that an interrupted run never leaves a half-written file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            write(fh)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_csv(result: Result, path: Path) -> None:
    """``time`` column then every recorded output, named ``<instance>.<variable>``."""
    table = np.column_stack([result.time, result.data])
    header = ",".join(["time", *result.columns])
    atomic_write(path, lambda fh: np.savetxt(fh, table, delimiter=",", header=header,
                                             comments="", fmt="%.10g"))


def metrics(result: Result, scenario: Scenario) -> dict[str, float]:
    """The scenario's metrics, in SI units."""
    return {m.name: m.evaluate(result[m.column]) for m in scenario.metrics}


def format_summary(values: dict[str, float], scenario: Scenario, label: str) -> str:
    """A short human-readable summary of one run."""
    lines = [f"{scenario.name} ({label}):"]
    for m in scenario.metrics:
        lines.append(f"  {m.name:<20} {values[m.name] * m.display_scale:12.4g} {m.display_unit}")
    return "\n".join(lines)
