"""What runs inside a Dask worker: one run of a study (every scenario, one table row) with
the FMUs the client shipped, written once per worker process. The embedded cluster preloads
this module (:func:`dask_setup`)."""
from __future__ import annotations

import os
import signal
import socket
import threading
import time
from collections.abc import Callable
from pathlib import Path

from cosim.build import DEFAULT_BUILD_DIR, install, source_hash
from cosim.monitor import COUPLING_OSCILLATION
from cosim.results import metrics
from cosim.run import run_scenario
from cosim.sweep.constraints import measure_of
from cosim.sweep.report import histories_of
from cosim.sweep.study import Run, Study
from cosim.sweep.table import FAILED, OK
from cosim.system import SUSPENSIONS


def _host() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def run_point(run: Run, study: Study, build_dir: Path = DEFAULT_BUILD_DIR) -> dict:
    """Simulate ``run`` on every scenario of the study (:func:`cosim.run.run_scenario`, FMUs
    from ``build_dir``) and return its table row. A scenario that fails (FMU error, bad
    parameter, divergence, a coupling the monitor found oscillating) leaves its metrics (and
    measures) empty and its message in ``error``; the other scenarios still run. The row
    also carries the histories of the metrics' columns (cosim.sweep.report)."""
    started = time.perf_counter()
    sections = study.sections(run)
    values, errors, histories = {}, [], {}
    for name in study.scenarios:
        try:
            scenario = study.scenario(name, sections)
            result, _ = run_scenario(
                scenario, run.suspension, study.master(name, sections),
                tyre=sections.get("tyre"), vehicle=sections.get("vehicle"),
                suspension_parameters=sections.get(SUSPENSIONS[run.suspension].section),
                build_dir=build_dir)
            unreliable = result.events_of(COUPLING_OSCILLATION)
            if unreliable:           # the coupling monitor: no metrics from such a run
                errors.append(f"{name}: {unreliable[0].message}")
                continue
            histories[name] = histories_of(study, name, result)     # for the study's report
            values.update({f"{name}.{k}": v for k, v in metrics(result, scenario).items()})
            values.update({a: measure_of(a).evaluate(result) for a in study.outputs()
                           if a.startswith(f"{name}.") and measure_of(a)})
        except Exception as exc:  # recorded in the table; the study goes on
            errors.append(f"{name}: {' '.join(str(exc).split()) or type(exc).__name__}")
    return {"histories": histories, "run": run.id, "suspension": run.suspension,
            "status": FAILED if errors else OK,
            "error": "; ".join(errors) or None, "wall_time": time.perf_counter() - started,
            "worker": _host(), **study.shown(run), **{m: values.get(m) for m in study.outputs()}}


_LOCK = threading.Lock()       # one co-simulation at a time per process (pythonfmu state)
_LOADED: dict[str, str] = {}   # FMU name -> source hash of the build this process holds


def _local_build(blobs: dict[str, tuple[str, bytes]]) -> Path:
    """Write the shipped FMUs, with their source-hash stamps, once into this worker process's
    own build folder, so processes never race on unpacking and nothing is rebuilt there.
    A process keeps the Python modules of the first build of an FMU it loads, so a worker
    refuses another build, and a worker whose sources differ from the client's."""
    from distributed import get_worker

    folder = Path(get_worker().local_directory) / "his-fmus"
    for name, (digest, data) in blobs.items():
        if name in _LOADED:
            if _LOADED[name] != digest:
                raise RuntimeError(f"this worker process holds another build of {name}; restart "
                                   "the cluster's workers after changing the FMU sources")
            continue
        if source_hash(name) != digest:
            raise RuntimeError(f"the FMU sources of {name} on this worker differ from the "
                               "client's: install the same version everywhere")
        folder.mkdir(parents=True, exist_ok=True)
        install(folder, name, data, digest)
        _LOADED[name] = digest
    return folder


def ship(blobs: dict) -> dict:
    """The FMU files as a task result: every worker that runs a study gets a copy."""
    return blobs


def task(run: Run, study: Study, blobs: dict, runner: Callable) -> dict:
    """The Dask task: ``runner(run, study, build folder)`` with the shipped FMUs ``blobs``
    (name -> (source hash, bytes): :func:`_local_build`), one run at a time per process;
    returns the runner's table row."""
    with _LOCK:
        return runner(run, study, _local_build(blobs))


def dask_setup(worker) -> None:
    """Dask preload of the embedded cluster's workers: a worker its nanny restarts ignores
    Ctrl-C too (:func:`cosim.sweep.execution.cluster_client`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
