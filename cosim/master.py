"""The master algorithm: load the FMUs with fmpy, initialise them, step them, hand values on.

Data flow: scenario -> :func:`simulate` (this module) -> FMU instances -> recorder -> results.
Each communication step exchanges every connection once (outputs at t feed inputs for the step
from t to t + h: Jacobi coupling with zero-order hold) and then steps every instance.
"""
from __future__ import annotations

import ctypes
import math
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

from cosim.system import System

_OK_OR_WARNING = 1
_STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}


class SimulationError(RuntimeError):
    """A run that cannot go on: an FMU error, a bad parameter, a diverging variable."""


@dataclass
class LogRecord:
    instance: str
    status: str
    message: str


class FmuInstance:
    """One instantiated FMU with fast, preallocated access to its Real variables."""

    def __init__(self, name: str, unzipdir: str, model_description, log: list[LogRecord]):
        self.name = name
        self.md = model_description
        self.variables = {v.name: v for v in model_description.modelVariables}
        self._log = log
        self.slave = FMU2Slave(guid=model_description.guid, unzipDirectory=unzipdir,
                               modelIdentifier=model_description.coSimulation.modelIdentifier,
                               instanceName=name)
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._on_log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=True)
        dll = self.slave.dll
        self._get = dll.fmi2GetReal
        self._set = dll.fmi2SetReal
        self._step = dll.fmi2DoStep
        self._step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
        self._component = self.slave.component

    def _on_log(self, env, instance, status, category, message):
        text = message.decode("utf-8", "replace") if message else ""
        text = text.removeprefix(f"{self.name}: ")   # our FMUs name their instance
        self._log.append(LogRecord(self.name, _STATUS.get(status, str(status)), text))

    def failed(self) -> bool:
        """Whether this instance logged an error (our FMUs report some errors only so)."""
        return any(r.instance == self.name and r.status in ("error", "fatal") for r in self._log)

    def errors(self) -> str:
        """The error messages this instance logged, joined on one line."""
        msgs = [r.message for r in self._log if r.instance == self.name
                and r.status in ("error", "fatal", "discard")]
        return "; ".join(dict.fromkeys(msgs)) or "no message from the FMU"

    def vr(self, names: list[str]) -> "ctypes.Array":
        missing = [n for n in names if n not in self.variables]
        if missing:
            raise SimulationError(f"{self.name}: no variable named {', '.join(missing)} "
                                  f"in FMU {self.md.modelName}")
        return (ctypes.c_uint * len(names))(*(self.variables[n].valueReference for n in names))

    def get(self, vrs, out: np.ndarray) -> None:
        """Read Real values for ``vrs`` into the float64 array ``out``."""
        status = self._get(self._component, vrs, len(vrs),
                           out.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
        if status > _OK_OR_WARNING:
            raise SimulationError(f"{self.name}: reading outputs failed: {self.errors()}")

    def set(self, vrs, values: np.ndarray) -> None:
        status = self._set(self._component, vrs, len(vrs),
                           values.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
        if status > _OK_OR_WARNING:
            raise SimulationError(f"{self.name}: setting inputs failed: {self.errors()}")

    def do_step(self, t: float, h: float) -> None:
        if self._step(self._component, t, h, 1) > _OK_OR_WARNING:
            raise SimulationError(f"{self.name}: step at t = {t:.4f} s failed: {self.errors()}")

    def set_parameters(self, values: dict) -> None:
        for key, value in values.items():
            if key not in self.variables:
                raise SimulationError(f"{self.name}: unknown parameter {key!r} for FMU "
                                      f"{self.md.modelName}")
            var = self.variables[key]
            ref = [var.valueReference]
            if var.type == "Real":
                self.slave.setReal(ref, [float(value)])
            elif var.type == "Integer":
                self.slave.setInteger(ref, [int(value)])
            elif var.type == "Boolean":
                self.slave.setBoolean(ref, [bool(value)])
            else:
                self.slave.setString(ref, [str(value)])

    def call(self, what: str, fn: Callable, *args):
        """Call an fmpy method and turn a failure into a SimulationError with the FMU's log."""
        try:
            return fn(*args)
        except SimulationError:
            raise
        except Exception as exc:  # fmpy raises FMICallException on error status
            raise SimulationError(f"{self.name}: {what} failed: {self.errors()}") from exc

    def free(self) -> None:
        try:
            self.slave.terminate()
        except Exception:
            pass
        self.slave.freeInstance()


@dataclass
class Link:
    """All connections from one source instance to one target instance, as value-reference arrays."""

    source: FmuInstance
    target: FmuInstance
    source_vrs: "ctypes.Array"
    target_vrs: "ctypes.Array"
    buffer: np.ndarray

    def transfer(self) -> None:
        self.source.get(self.source_vrs, self.buffer)
        self.target.set(self.target_vrs, self.buffer)


class Recorder:
    """The observer: every output of every instance at every communication point."""

    def __init__(self, instances: list[FmuInstance], n_samples: int):
        self.columns: list[str] = []
        self._reads = []
        for inst in instances:
            names = [v.name for v in inst.md.modelVariables
                     if v.causality == "output" and v.type == "Real"]
            self.columns += [f"{inst.name}.{n}" for n in names]
            self._reads.append((inst, inst.vr(names), len(names)))
        self.time = np.zeros(n_samples)
        self.data = np.zeros((n_samples, len(self.columns)))
        self.count = 0

    def sample(self, t: float) -> None:
        row = self.data[self.count]
        col = 0
        for inst, vrs, n in self._reads:
            inst.get(vrs, row[col:col + n])
            col += n
        self.time[self.count] = t
        self.count += 1
        if not np.isfinite(row).all():
            bad = [self.columns[i] for i in np.flatnonzero(~np.isfinite(row))]
            raise SimulationError(f"the run diverged at t = {t:.4f} s: {', '.join(bad[:5])} "
                                  "is not finite")

    def result(self) -> "Result":
        return Result(self.time[:self.count].copy(), list(self.columns),
                      self.data[:self.count].copy())


@dataclass
class Result:
    """Recorded time series: ``time`` (n,), ``columns`` (m names), ``data`` (n, m)."""

    time: np.ndarray
    columns: list[str]
    data: np.ndarray

    def __getitem__(self, column: str) -> np.ndarray:
        try:
            return self.data[:, self.columns.index(column)]
        except ValueError:
            raise KeyError(column) from None


def _links(system: System, instances: dict[str, FmuInstance]) -> list[Link]:
    grouped: dict[tuple[str, str], list] = {}
    for conn in system.connections:
        grouped.setdefault((conn.source, conn.target), []).append(conn)
    links = []
    for (src, dst), conns in grouped.items():
        links.append(Link(instances[src], instances[dst],
                          instances[src].vr([c.output for c in conns]),
                          instances[dst].vr([c.input for c in conns]),
                          np.zeros(len(conns))))
    return links


def simulate(system: System, fmus: dict[str, Path], stop_time: float, step: float,
             progress: Callable[[float], None] | None = None,
             log: list[LogRecord] | None = None) -> tuple[Result, list[LogRecord]]:
    """Run ``system`` from 0 to ``stop_time`` (rounded up to whole steps) with step ``step``.

    ``fmus`` maps FMU names to built ``.fmu`` files. Returns the recorded outputs and the log
    (warnings included; pass ``log`` to keep it when the run fails). Raises
    :class:`SimulationError` on any failure, after freeing every instance.
    """
    if not (step > 0 and math.isfinite(step)):
        raise SimulationError(f"communication step = {step!r} s must be positive")
    if not (stop_time > 0 and math.isfinite(stop_time)):
        raise SimulationError(f"stop time = {stop_time!r} s must be positive")
    n_steps = max(1, math.ceil(stop_time / step - 1e-9))
    log = [] if log is None else log
    instances: dict[str, FmuInstance] = {}
    try:
        unzipped = {}
        for comp in system.components:
            if comp.fmu not in unzipped:
                unzipdir = unpack(Path(fmus[comp.fmu]))
                unzipped[comp.fmu] = (unzipdir, read_model_description(unzipdir))
            unzipdir, md = unzipped[comp.fmu]
            instances[comp.name] = FmuInstance(comp.name, unzipdir, md, log)
        links = _links(system, instances)
        _initialise(system, instances, links, stop_time)
        recorder = Recorder(list(instances.values()), n_steps + 1)
        recorder.sample(0.0)
        order = list(instances.values())
        for k in range(n_steps):
            t = k * step
            for link in links:
                link.transfer()
            for inst in order:
                inst.do_step(t, step)
            recorder.sample((k + 1) * step)
            if progress is not None:
                progress((k + 1) * step)
        return recorder.result(), log
    finally:
        for inst in instances.values():
            inst.free()


def unpack(fmu: Path) -> str:
    """Extract ``fmu`` once beside itself and keep it: the Python modules an FMU imports stay
    cached in this process, so their files must outlive the run (and serve the next one)."""
    stat = fmu.stat()
    stamp = f"{stat.st_size} {stat.st_mtime_ns}"
    folder = fmu.parent / f".{fmu.stem}.unpacked"
    stamp_file = folder / ".stamp"
    if not (stamp_file.is_file() and stamp_file.read_text() == stamp):
        tmp = Path(tempfile.mkdtemp(prefix=f".{fmu.stem}.", dir=fmu.parent))
        extract(str(fmu), unzipdir=str(tmp))
        (tmp / ".stamp").write_text(stamp)
        if folder.exists():
            shutil.rmtree(folder)
        os.replace(tmp, folder)
    return str(folder)


def _initialise(system: System, instances: dict[str, FmuInstance], links: list[Link],
                stop_time: float) -> None:
    """FMI initialisation, instance by instance in the system's order: before an instance
    leaves initialisation mode it receives the outputs of those that already left it."""
    for comp in system.components:
        inst = instances[comp.name]
        inst.call("setting up the experiment", inst.slave.setupExperiment, None, 0.0, stop_time)
        inst.call("entering initialisation", inst.slave.enterInitializationMode)
        inst.call("setting parameters", inst.set_parameters, comp.parameters)
    done: set[str] = set()
    for comp in system.components:
        for link in links:
            if link.target.name == comp.name and link.source.name in done:
                link.transfer()
        inst = instances[comp.name]
        inst.call("initialisation", inst.slave.exitInitializationMode)
        if inst.failed():
            raise SimulationError(f"{inst.name}: initialisation failed: {inst.errors()}")
        done.add(comp.name)
