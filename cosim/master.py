"""The master algorithm: load the FMUs with fmpy, initialise them, step them, hand values on.

Data flow: scenario -> :func:`simulate` (this module) -> FMU instances -> bus -> recorder ->
results. Every output of every instance lives in one row, the *bus*. At each communication
point the bus is made consistent (:meth:`Bus.exchange`: instances are read in the system's
exchange order, each after its inputs were set from the bus, so direct feed-through such as
slip angle -> tyre force is resolved in one pass), recorded, and then the instances step:

- ``jacobi``: every instance steps from t to t + h with its inputs held at their values at t,
  or (``extrapolation`` 1 or 2) at their value at the step's midpoint t + h/2, extrapolated
  (linearly or quadratically) from the last communication points. The sources of connections
  marked ``sequential`` or ``interpolate`` (the *leaders*) step first: their targets get the
  source's output at t + h, or the midpoint interpolated between t and t + h;
- ``gauss-seidel``: instances step one after the other in the system's component order, each
  with the inputs the bus holds at that moment, so later ones see the earlier ones' outputs
  at t + h.
"""
from __future__ import annotations

import contextlib
import ctypes
import hashlib
import json
import math
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pythonfmu.builder  # noqa: F401  (why: below the imports)
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from cosim.monitor import MIN_SAMPLES, coupling_oscillation
from cosim.result import Result, flag_events
from cosim.settings import MasterSettings, check_setting
from cosim.system import System

# pythonfmu is imported above so that the installed one is in sys.modules before any FMU
# runs in this process: an FMU's resources hold a copy without its binaries, which the first
# FMU to import pythonfmu would put there, and a build later in the process (cosim.build)
# would then find no binary.
_OK_OR_WARNING = 1
_STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}


class SimulationError(RuntimeError):
    """A run that cannot go on: an FMU error, a bad parameter, a diverging variable."""


@dataclass
class LogRecord:
    """A message of an instance or of the master, as text: ``instance`` names who logged it,
    ``status`` is the FMI status name (ok, warning, discard, error, fatal). What a caller acts
    on is the run's :class:`cosim.result.Event` records (``Result.events``), not these."""

    instance: str
    status: str
    message: str


class FmuInstance:
    """One instantiated FMU with fast, preallocated access to its Real variables.

    ``name`` is the instance name, ``unzipdir`` the FMU's unpacked folder and
    ``model_description`` fmpy's reading of it; the instance's messages are appended to ``log``.
    """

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
        self._get_state, self._set_state = dll.fmi2GetFMUstate, dll.fmi2SetFMUstate
        self._get_state.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_void_p)]
        self._set_state.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
        self._component = self.slave.component

    def _on_log(self, env, instance, status, category, message):
        text = message.decode("utf-8", "replace") if message else ""
        text = text.removeprefix(f"{self.name}: ")   # our FMUs name their instance
        text = text.replace("%%", "%")   # the message is a printf format (FMI 2.0), no arguments
        self._log.append(LogRecord(self.name, _STATUS.get(status, str(status)), text))

    def failed(self) -> bool:
        """Whether this instance logged an error (our FMUs report some errors only so)."""
        return any(r.instance == self.name and r.status in ("error", "fatal") for r in self._log)

    def errors(self) -> str:
        """The error messages this instance logged, joined on one line."""
        msgs = [r.message for r in self._log if r.instance == self.name
                and r.status in ("error", "fatal", "discard")]
        return "; ".join(dict.fromkeys(msgs)) or "no message from the FMU"

    def vr(self, names: list[str]) -> ctypes.Array:
        """The value references of the variables ``names``, as a C array for :meth:`get` and
        :meth:`set`; a SimulationError naming those the FMU does not have."""
        missing = [n for n in names if n not in self.variables]
        if missing:
            raise SimulationError(f"{self.name}: no variable named {', '.join(missing)} "
                                  f"in FMU {self.md.modelName}")
        return (ctypes.c_uint * len(names))(*(self.variables[n].valueReference for n in names))

    def get(self, vrs, out) -> None:
        """Read Real values for ``vrs`` into the double pointer ``out``."""
        if self._get(self._component, vrs, len(vrs), out) > _OK_OR_WARNING:
            raise SimulationError(f"{self.name}: reading outputs failed: {self.errors()}")

    def set(self, vrs, values) -> None:
        """Set Real inputs ``vrs`` from the double pointer ``values``."""
        if self._set(self._component, vrs, len(vrs), values) > _OK_OR_WARNING:
            raise SimulationError(f"{self.name}: setting inputs failed: {self.errors()}")

    def do_step(self, t: float, h: float) -> None:
        """Step from time ``t`` by ``h`` (s); a SimulationError with the FMU's log if it fails."""
        if self._step(self._component, t, h, 1) > _OK_OR_WARNING:
            raise SimulationError(f"{self.name}: step at t = {t:.4f} s failed: {self.errors()}")

    def get_state(self, previous: ctypes.c_void_p | None = None) -> ctypes.c_void_p:
        """The FMU's state now (its get-state call, bound in ``__init__``: fmi2GetFMUstate),
        saved into ``previous`` (a state of this instance, overwritten: no allocation) or a new
        one; free it with :meth:`free_state`."""
        state = ctypes.c_void_p() if previous is None else previous
        if self._get_state(self._component, ctypes.byref(state)) > _OK_OR_WARNING:
            raise SimulationError(f"{self.name}: saving the FMU state failed: {self.errors()}")
        return state

    def set_state(self, state: ctypes.c_void_p) -> None:
        """Restore the FMU to ``state`` (its set-state call, bound in ``__init__``:
        fmi2SetFMUstate)."""
        if self._set_state(self._component, state) > _OK_OR_WARNING:
            raise SimulationError(f"{self.name}: restoring the FMU state failed: "
                                  f"{self.errors()}")

    def free_state(self, state: ctypes.c_void_p) -> None:
        """Free ``state`` (fmi2FreeFMUstate)."""
        self.slave.freeFMUstate(state)

    def set_parameters(self, values: dict) -> None:
        """Set ``values`` (variable name -> value), each as its variable's FMI type; a
        SimulationError for a name the FMU does not have."""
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
        """``fn(*args)``, an fmpy method, and what it returns; a failure becomes a
        SimulationError that says ``what`` failed, with the FMU's log."""
        try:
            return fn(*args)
        except SimulationError:
            raise
        except Exception as exc:  # fmpy raises FMICallException on error status
            raise SimulationError(f"{self.name}: {what} failed: {self.errors()}") from exc

    def free(self) -> None:
        """Terminate (where the instance still can) and free the instance."""
        with contextlib.suppress(Exception):    # a failed instance may refuse to terminate
            self.slave.terminate()
        self.slave.freeInstance()


def _pointer(array: np.ndarray, offset: int = 0):
    return ctypes.cast(array.ctypes.data + 8 * offset, ctypes.POINTER(ctypes.c_double))


class _Inputs:
    """How one instance's inputs are set from the bus: the bus entries they take (``gather``),
    a buffer for the values, and which of them are held, interpolated or sequential."""

    def __init__(self, inst: FmuInstance, vrs, gather: np.ndarray, couplings: list[str]):
        self.inst, self.vrs, self.gather = inst, vrs, gather
        self.buffer = np.zeros(len(gather))
        self.ptr = _pointer(self.buffer)
        kind = np.array(couplings)
        self.hold, self.interp, self.seq = (kind == "hold", kind == "interpolate",
                                            kind == "sequential")
        self.hold_source = gather[self.hold]
        self.interp_source, self.seq_source = gather[self.interp], gather[self.seq]
        self.after_leaders = bool(self.interp.any() or self.seq.any())

    def fill(self, mid: np.ndarray, row: np.ndarray) -> None:
        """Midpoint values from the extrapolated row ``mid``, held ones from ``row``."""
        mid.take(self.gather, out=self.buffer)
        self.buffer[self.hold] = row[self.hold_source]

    def set(self) -> None:
        self.inst.set(self.vrs, self.ptr)


class Bus:
    """Every Real output of every instance in one row, and the plan that hands them to inputs.

    ``columns`` names the row's entries ``<instance>.<output>``. The plan follows the
    connections of ``system`` between ``instances`` (by instance name); a SimulationError for
    a connection from an output that does not exist, or an instance with sequential or
    interpolated inputs that is the source of such inputs too.
    """

    def __init__(self, system: System, instances: dict[str, FmuInstance]):
        self.columns: list[str] = []
        self.row = np.zeros(sum(len(self._outputs(i)) for i in instances.values()))
        self._reads: dict[str, tuple] = {}
        for inst in instances.values():
            names = self._outputs(inst)
            start = len(self.columns)
            self.columns += [f"{inst.name}.{n}" for n in names]
            self._reads[inst.name] = (inst, inst.vr(names), _pointer(self.row, start))
        index = {c: i for i, c in enumerate(self.columns)}
        incoming: dict[str, list] = {}
        for conn in system.connections:
            key = f"{conn.source}.{conn.output}"
            if key not in index:
                raise SimulationError(f"connection from {key}: no such output")
            incoming.setdefault(conn.target, []).append(conn)
        self._writes: dict[str, _Inputs] = {}
        leaders = set()
        for target, conns in incoming.items():
            gather = np.array([index[f"{c.source}.{c.output}"] for c in conns])
            plan = self._writes[target] = _Inputs(
                instances[target], instances[target].vr([c.input for c in conns]), gather,
                [c.coupling for c in conns])
            if plan.after_leaders:
                leaders.update(c.source for c in conns
                               if c.coupling in ("interpolate", "sequential"))
        # inputs set to their midpoint values before any instance steps, and after the leaders
        self._extrapolated = [p for p in self._writes.values()
                              if not p.after_leaders and not p.hold.all()]
        self._after = [p for p in self._writes.values() if p.after_leaders]
        for name in leaders.intersection(p.inst.name for p in self._after):
            raise SimulationError(f"{name} has sequential or interpolated inputs and is the "
                                  "source of such inputs: no instance can step first")
        # Jacobi stepping order: the leaders first
        names = [c.name for c in system.components]
        self.leaders = [instances[n] for n in names if n in leaders]
        self.followers = [instances[n] for n in names if n not in leaders]
        self.history = np.zeros((3, len(self.row)))   # consistent rows at t, t - h, t - 2h
        self.history_time = np.zeros(3)               # their times (error control)
        self.history_count = 0                        # how many of them are distinct points
        # what the error control judges: the sources of every input that is not held (a
        # sequential one too: its smoothness tells whether the stiff loop is resolved)
        self.judged = np.array(sorted({index[f"{c.source}.{c.output}"]
                                       for c in system.connections if c.coupling != "hold"}),
                               dtype=int)
        units = {f"{i.name}.{n}": i.variables[n].unit for i in instances.values()
                 for n in self._outputs(i)}
        self.judged_floor = np.array([ERROR_FLOOR.get(units[self.columns[k]], 1.0)
                                      for k in self.judged])
        self.breakpoint_columns = np.array([index[c] for c in self.columns
                                            if c.partition(".")[2] == BREAKPOINT_OUTPUT], int)
        self.order = [n for n in system.exchange_order()]
        position = {n: k for k, n in enumerate(self.order)}
        # FMUs whose outputs depend on no input (ModelStructure dependencies="") are read
        # without setting their inputs first, and their inputs are set once, at the end
        self._direct = {n for n, inst in instances.items()
                        if any(u.dependencies is None or u.dependencies for u in inst.md.outputs)}
        self._last = [n for n in self.order if n not in self._direct and n in incoming]
        # direct feed-through FMUs fed by one read later in the order: set and read again
        self._again = [n for n in self.order if n in self._direct and any(
            position[c.source] >= position[n] for c in incoming.get(n, []))]

    @staticmethod
    def _outputs(inst: FmuInstance) -> list[str]:
        return [v.name for v in inst.md.modelVariables
                if v.causality == "output" and v.type == "Real"]

    def read(self, name: str) -> None:
        """Read the outputs of the instance ``name`` into the bus."""
        inst, vrs, ptr = self._reads[name]
        inst.get(vrs, ptr)

    def write(self, name: str) -> None:
        """Set the inputs of ``name`` from the bus."""
        plan = self._writes.get(name)
        if plan is not None:
            self.row.take(plan.gather, out=plan.buffer)
            plan.set()

    def remember(self, first: bool = False) -> None:
        """Push the consistent row into the history (the first one fills it)."""
        if first:
            self.history[:] = self.row
        else:
            self.history[2] = self.history[1]
            self.history[1] = self.history[0]
            self.history[0] = self.row

    def remember_at(self, t: float) -> None:
        """Push the consistent row at time ``t`` into the history (error control: the points
        are not evenly spaced, so their times are kept)."""
        self.history[1:] = self.history[:-1].copy()
        self.history_time[1:] = self.history_time[:-1].copy()
        self.history[0], self.history_time[0] = self.row, t
        self.history_count = min(self.history_count + 1, len(self.history_time))

    def next_breakpoint(self, t: float) -> float:
        """The earliest time after ``t`` at which an instance declares a breakpoint of its
        outputs (its :data:`BREAKPOINT_OUTPUT`), or infinity."""
        ahead = self.row[self.breakpoint_columns]
        ahead = ahead[ahead > t * (1.0 + 1e-12) + 1e-12]
        return float(ahead.min()) if ahead.size else math.inf

    def write_extrapolated(self, coefficients: np.ndarray) -> None:
        """Set every input to the polynomial extrapolation of its history to the step's
        midpoint (inputs marked hold keep their value at the step start). ``coefficients`` are
        the weights of u(t), u(t - h), u(t - 2h) (:func:`midpoint_weights`). Targets of the
        leaders are only filled in here and set by :meth:`write_from_leaders`."""
        mid = coefficients @ self.history
        row = self.row
        for plan in self._extrapolated:
            plan.fill(mid, row)
            plan.set()
        for plan in self._after:
            plan.fill(mid, row)

    def write_from_leaders(self, weights: tuple[float, np.ndarray]) -> None:
        """After the leaders stepped: read their outputs at t + h and set the sequential
        inputs to them, the interpolated ones to ``new * u(t + h) + old @ [u(t), u(t - h),
        u(t - 2h)]`` (the step midpoint), with ``weights`` = ``(new, old)`` from
        :func:`midpoint_weights`."""
        new, old = weights
        for inst in self.leaders:
            self.read(inst.name)
        row = self.row
        for plan in self._after:
            plan.buffer[plan.interp] = new * row[plan.interp_source] \
                + old @ self.history[:, plan.interp_source]
            plan.buffer[plan.seq] = row[plan.seq_source]
            plan.set()

    def jacobi_step(self, t: float, h: float, extrapolate: np.ndarray,
                    interpolate: tuple[float, np.ndarray]) -> None:
        """One Jacobi step from ``t`` by ``h`` with extrapolated inputs: every input set to
        its midpoint value (:meth:`write_extrapolated`), the leaders stepped, their targets
        set (:meth:`write_from_leaders`), the followers stepped."""
        self.write_extrapolated(extrapolate)
        for inst in self.leaders:
            inst.do_step(t, h)
        self.write_from_leaders(interpolate)
        for inst in self.followers:
            inst.do_step(t, h)

    def exchange(self) -> None:
        """Make the bus consistent at the current communication point."""
        for name in self.order:
            if name in self._direct:
                self.write(name)
            self.read(name)
        for name in self._again:
            self.write(name)
            self.read(name)
        for name in self._last:
            self.write(name)


class Recorder:
    """The observer: the whole ``bus`` at every communication point, into rows preallocated
    for ``n_samples`` points (doubled when a run with error control needs more), each marked
    whether it lies on the run's uniform output grid."""

    def __init__(self, bus: Bus, n_samples: int):
        self.bus = bus
        self.time = np.zeros(n_samples)
        self.data = np.zeros((n_samples, len(bus.columns)))
        self.on_grid = np.ones(n_samples, dtype=bool)
        self.count = 0
        self.stepping: dict = {}    # the algorithm's account of its steps (Result.stepping)

    def sample(self, t: float, on_grid: bool = True) -> None:
        """Record the bus at time ``t`` (s); a SimulationError naming the outputs that are not
        finite (the run diverged)."""
        row = self.bus.row
        if not math.isfinite(row.sum()) and not np.isfinite(row).all():   # cheap test first
            bad = [self.bus.columns[i] for i in np.flatnonzero(~np.isfinite(row))]
            raise SimulationError(f"the run diverged at t = {t:.4f} s: {', '.join(bad[:5])} "
                                  "is not finite")
        if self.count == len(self.time):
            self.time = np.resize(self.time, 2 * self.count)
            self.data = np.resize(self.data, (2 * self.count, self.data.shape[1]))
            self.on_grid = np.resize(self.on_grid, 2 * self.count)
        self.data[self.count] = row
        self.time[self.count] = t
        self.on_grid[self.count] = on_grid
        self.count += 1

    def result(self) -> Result:
        """The samples recorded so far, as a :class:`cosim.result.Result` of copies."""
        n = self.count
        return Result(self.time[:n].copy(), list(self.bus.columns), self.data[:n].copy(),
                      on_grid=self.on_grid[:n].copy())


def lagrange_weights(nodes, point: float) -> np.ndarray:
    """Weights w with p(point) = sum(w * p(nodes)) for every polynomial p of degree
    len(nodes) - 1 (extrapolation or interpolation on the communication points)."""
    nodes = np.asarray(nodes, dtype=float)
    weights = np.ones(len(nodes))
    for j, xj in enumerate(nodes):
        for m, xm in enumerate(nodes):
            if m != j:
                weights[j] *= (point - xm) / (xj - xm)
    return weights


def midpoint_weights(order: int, ratio: float = 1.0) -> tuple[np.ndarray, tuple]:
    """Weights for the midpoint of a step of ``ratio`` times the regular step h, in units of h:
    of u(t), u(t - h), u(t - 2h) to extrapolate (order 0, 1, 2: for the regular step 1; 1.5,
    -0.5; 1.875, -1.25, 0.375), and (weight of u(t + ratio*h), weights of the history) to
    interpolate (order 1: 0.5 and 0.5; order 2: 0.375 and 0.75, -0.125 for the regular step)."""
    mid = 0.5 * ratio
    extrapolate = np.zeros(3)
    extrapolate[:order + 1] = lagrange_weights([0.0, -1.0, -2.0][:order + 1], mid)
    interpolate = np.zeros(3)
    if order:
        w = lagrange_weights([ratio, 0.0, -1.0][:order + 1], mid)
        interpolate[:order] = w[1:]
        return extrapolate, (w[0], interpolate)
    return extrapolate, (0.0, interpolate)


def communication_points(stop_time: float, step: float) -> np.ndarray:
    """0, h, 2h, ... up to ``stop_time``, which is always the last point (the last step is
    shorter when h does not divide the stop time)."""
    times = np.arange(math.floor(stop_time / step + 1e-9) + 1) * step
    if stop_time - times[-1] > 1e-9 * step:
        return np.append(times, stop_time)
    times[-1] = stop_time            # the rounding of n*h
    return times


# Bounds on the work of one run, checked before anything is instantiated. The recorder holds
# every output of every instance at every communication point (80 columns for the HIS car:
# 0.64 GB at MAX_STEPS, twice that while the result is copied), and the HIS car steps about
# 2000 times a second (docs/cosimulation.md): MAX_STEPS is some 8 minutes of computing.
MAX_STEPS = 1_000_000
MAX_STOP_TIME = 1e4      # s, beyond any manoeuvre: 2.8 hours of driving


def check_run(stop_time: float, step: float) -> int:
    """The number of communication steps of a run from 0 to ``stop_time``; a one-line
    ValueError naming the value and the limit for a step or stop time that is not positive,
    a stop time beyond MAX_STOP_TIME or more than MAX_STEPS steps."""
    check_setting("step", step)
    if not (stop_time > 0 and math.isfinite(stop_time)):
        raise ValueError(f"stop time = {stop_time!r} s must be a positive number")
    if stop_time > MAX_STOP_TIME:
        raise ValueError(f"stop time = {stop_time:g} s is beyond the longest run the master "
                         f"accepts, {MAX_STOP_TIME:g} s")
    steps = stop_time / step
    if steps > MAX_STEPS:
        raise ValueError(f"stop time {stop_time:g} s with communication step {step:g} s is "
                         f"{steps:.3g} steps, more than the {MAX_STEPS:,} the master accepts "
                         f"(recording them needs memory for each): use a step of at least "
                         f"{stop_time / MAX_STEPS:.3g} s")
    return max(1, math.ceil(steps - 1e-9))


def simulate(system: System, fmus: dict[str, Path], stop_time: float,
             master: MasterSettings = MasterSettings(),
             progress: Callable[[float], None] | None = None,
             log: list[LogRecord] | None = None) -> tuple[Result, list[LogRecord]]:
    """Run ``system`` from 0 to ``stop_time`` as ``master`` says: with error control (its
    tolerance, within its smallest and largest step: :class:`ErrorControl`) or with a fixed
    communication step (the last step is shorter when the step does not divide
    ``stop_time``), with its coupling scheme and extrapolation.

    ``fmus`` maps FMU names to built ``.fmu`` files. Returns the recorded outputs with the
    run's events (:class:`cosim.result.Event`: each flag output that was set,
    :func:`cosim.result.flag_events`, and the coupling monitor's finding when the coupling
    oscillated, :mod:`cosim.monitor`) and the master's account of its steps
    (``Result.stepping``), and the log (warnings included, the monitor's too; pass ``log`` to
    keep it when the run fails). Raises ValueError for a run beyond the bounds
    (:func:`check_run`), before anything is instantiated, and :class:`SimulationError` on any
    failure, after freeing every instance.
    """
    check_run(stop_time, master.step or master.max_step)
    log = [] if log is None else log
    instances: dict[str, FmuInstance] = {}
    with deferred_interrupts() as interrupted:
        try:
            instantiate(system, fmus, log, instances)
            bus = Bus(system, instances)
            _initialise(system, instances, bus, stop_time)
            if interrupted:
                raise KeyboardInterrupt
            if master.error_controlled:
                recorder = ErrorControl(master, instances, bus, log).run(
                    stop_time, progress, interrupted)
            else:
                recorder = _fixed_step(system, instances, bus, master, stop_time, progress,
                                       interrupted)
            result = recorder.result()
            result.stepping = recorder.stepping
            result.events = flag_events(result)
            coupled = sorted({f"{c.source}.{c.output}" for c in system.connections})
            oscillation = coupling_oscillation(
                result.time, result.data[:, [result.columns.index(c) for c in coupled]], coupled)
            if oscillation is not None:
                event = oscillation.event()
                result.events = sorted([*result.events, event], key=lambda e: e.time)
                log.append(LogRecord(event.instance, "warning", event.message))
            return result, log
        finally:
            for inst in instances.values():
                inst.free()


def _fixed_step(system: System, instances: dict[str, FmuInstance], bus: Bus,
                master: MasterSettings, stop_time: float, progress, interrupted) -> Recorder:
    """Step every instance with the fixed communication step of ``master`` to ``stop_time``
    and return the recorder with every communication point."""
    step, algorithm, extrapolation = master.step, master.algorithm, master.extrapolation
    times = communication_points(stop_time, step)
    recorder = Recorder(bus, len(times))
    recorder.stepping = {"mode": "fixed", "accepted": len(times) - 1, "rejected": 0,
                         "smallest_step": float(np.diff(times).min()), "largest_step": step}
    steppers = [instances[c.name] for c in system.components]
    extrapolate, interpolate = midpoint_weights(extrapolation)
    for k, (t, t_next) in enumerate(zip(times[:-1].tolist(), times[1:].tolist())):
        # every step is exactly `step` (k*h - (k-1)*h would vary in the last bits), but
        # the last one, which is shorter when step does not divide the stop time
        short = t_next - t < step * (1.0 - 1e-9)
        h = t_next - t if short else step
        bus.exchange()
        recorder.sample(t)
        if algorithm == "jacobi" and extrapolation:
            if short:
                extrapolate, interpolate = midpoint_weights(extrapolation, h / step)
            bus.remember(first=k == 0)
            bus.jacobi_step(t, h, extrapolate, interpolate)
        elif algorithm == "jacobi":
            for inst in steppers:
                inst.do_step(t, h)
        else:
            for inst in steppers:
                bus.write(inst.name)
                inst.do_step(t, h)
                bus.read(inst.name)
        if progress is not None:
            progress(t_next)
        if interrupted:
            raise KeyboardInterrupt
    bus.exchange()
    recorder.sample(stop_time)
    return recorder


# The error control judges each coupled signal's error against the largest magnitude the signal
# has had so far, but at least against this floor, by the signal's unit (other units: 1), so
# that a signal at rest is not judged by its rounding noise (docs/cosimulation.md).
ERROR_FLOOR = {"m": 1e-3, "m/s": 1e-2, "rad": 1e-3, "rad/s": 1e-2, "N": 10.0, "N.m": 1.0,
               "1": 1e-3}
BREAKPOINT_OUTPUT = "next_breakpoint"   # an instance's output: when its outputs next kink [s]
SAFETY, GROW, SHRINK = 0.8, 2.0, 0.2    # the step-size controller's factors
# its PI gains, in units of 1 / (order + 1): the exponents of this step's error and the last
# accepted step's (Gustafsson 1988; Hairer and Wanner, Solving ODEs II, IV.2); 1 and 0 would
# be the plain (integral) controller
PI_GAINS = (0.7, 0.4)
ERROR_FLOOR_PI = 1e-4    # the least error the PI controller counts (an exact step: 0)


class ErrorControl:
    """The error-controlled algorithm: Jacobi steps with the inputs extrapolated to the step
    midpoint (order ``master.extrapolation``), each judged after it was taken and, when its
    error is too large, undone from the instances' saved FMU states and taken again shorter.

    The error of a step is that of its inputs: for the source of every connection that is
    not held (extrapolated, interpolated, sequential), the value extrapolated from the
    communication points before to the step's midpoint against the midpoint value
    interpolated once the step's end is known, over ``master.tolerance`` times the signal's
    scale (its largest magnitude so far, at least :data:`ERROR_FLOOR`). A sequential source
    (the strut force) is judged so too: its targets get its value at the step's end, but
    whether it is smooth over the step tells whether the stiff loop it closes is resolved.
    The largest ratio is the step's error ``e``, accepted when at most 1; the next step is
    ``h * SAFETY * e ** (-0.7 / (order + 1)) * e_last ** (0.4 / (order + 1))`` (a PI
    controller, ``e_last`` the error of the step accepted before: :data:`PI_GAINS`; a step
    taken again after a rejection is ``h * SAFETY * e ** (-1 / (order + 1))``), within
    ``[SHRINK, GROW]`` times ``h`` and ``[min_step, max_step]``. Steps end
    exactly on the uniform output grid (every ``max_step``), on the breakpoints the instances
    declare (their :data:`BREAKPOINT_OUTPUT`) and at the stop time. A step of ``min_step``
    is accepted whatever its error, and counted.
    """

    def __init__(self, master: MasterSettings, instances: dict[str, FmuInstance], bus: Bus,
                 log: list[LogRecord]):
        self.master, self.bus, self.log = master, bus, log
        self.instances = list(instances.values())
        k = master.extrapolation + 1
        self.exponent = -1.0 / k
        self.pi_exponents = (-PI_GAINS[0] / k, PI_GAINS[1] / k)
        self.last_error = 1.0    # of the last accepted step (1: the plain controller first)
        self.stepping = {"mode": "error-controlled", "tolerance": master.tolerance,
                         "accepted": 0, "rejected": 0, "accepted_above_tolerance": 0,
                         "smallest_step": math.inf, "largest_step": 0.0,
                         "rollback_time": 0.0, "state_saving_time": 0.0}

    def _weights(self, h: float) -> tuple[np.ndarray, tuple[float, np.ndarray]]:
        """The extrapolation and interpolation weights (as :func:`midpoint_weights`) for a
        step of ``h`` from the history's points, at most as many as are known."""
        bus = self.bus
        n = min(self.master.extrapolation, bus.history_count - 1) + 1
        nodes = bus.history_time[:n] - bus.history_time[0]
        extrapolate = np.zeros(3)
        extrapolate[:n] = lagrange_weights(nodes, 0.5 * h)
        w = lagrange_weights(np.concatenate(([h], nodes[:n - 1])), 0.5 * h)
        interpolate = np.zeros(3)
        interpolate[:n - 1] = w[1:]
        return extrapolate, (float(w[0]), interpolate)

    def _attempt(self, t: float, h: float, weights) -> float:
        """Take the step from ``t`` by ``h`` with ``weights`` and return its error (infinity
        when an output is not finite)."""
        bus = self.bus
        extrapolate, interpolate = weights
        bus.jacobi_step(t, h, extrapolate, interpolate)
        bus.exchange()
        k = bus.judged
        used = extrapolate @ bus.history[:, k]
        new, old = interpolate
        known = new * bus.row[k] + old @ bus.history[:, k]
        error = float(np.max(np.abs(used - known) / (self.master.tolerance * self.scale),
                             initial=0.0))
        return error if math.isfinite(error) else math.inf

    def _factor(self, error: float, last: float | None = None) -> float:
        """How much longer (or shorter) the next step can be after ``error``, which grows
        as h ** (order + 1): with ``last``, the error of the step accepted before, the PI
        controller's factor (it damps the step sequence where a stability limit rather than
        accuracy bounds the step: the HIS struts' coupling), else the plain one."""
        if error == 0.0:
            return GROW
        if not math.isfinite(error):
            return SHRINK
        if last is None:
            factor = SAFETY * error ** self.exponent
        else:
            now, before = self.pi_exponents
            factor = SAFETY * error ** now * max(last, ERROR_FLOOR_PI) ** before
        return min(GROW, max(SHRINK, factor))

    def _next_step(self, h: float, error: float, proposed: float, rejected: bool) -> float:
        """The step after an accepted one of ``h`` with ``error``, ``proposed`` being what
        the controller had chosen before the step was cut to end on the grid or a
        breakpoint: a step cut short does not shorten the next. After a step that had to be
        taken again (``rejected``) the next is not longer (Hairer, Norsett and Wanner's
        rule: a step that just failed longer would likely fail again)."""
        master = self.master
        factor = self._factor(error, self.last_error)
        self.last_error = max(error, ERROR_FLOOR_PI)
        if rejected:
            factor = min(1.0, factor)
        return min(self.grid_step, max(master.min_step, h * factor,
                                       proposed if h < proposed and not rejected else 0.0))

    def run(self, stop_time: float, progress, interrupted) -> Recorder:
        """Step from 0 to ``stop_time``; the recorder holds every accepted step."""
        master, bus, stats = self.master, self.bus, self.stepping
        # the grid gives the coupling monitor enough samples however short the run
        grid_step = self.grid_step = min(master.max_step, stop_time / (MIN_SAMPLES - 1))
        recorder = Recorder(bus, int(stop_time / grid_step) + 64)
        recorder.stepping = stats
        bus.exchange()
        recorder.sample(0.0)
        bus.remember_at(0.0)
        self.scale = np.maximum(np.abs(bus.row[bus.judged]), bus.judged_floor)
        states = [None] * len(self.instances)
        saved_row = bus.row.copy()
        t, h, grid_index, rejected = 0.0, master.min_step, 1, False
        attempts = 0
        while t < stop_time:
            grid_time = min(grid_index * grid_step, stop_time)
            target = min(grid_time, bus.next_breakpoint(t))
            proposed = h
            left = target - t                      # end on the grid or the breakpoint:
            if left <= h + master.min_step and not (rejected and h < left):
                h = left                           # the rest at once (a retry cut below it
            elif left < 2.0 * h:                   # would fail at it again), or in two
                h = 0.5 * left                     # equal steps, not one and a short
            at_floor = proposed <= master.min_step * (1.0 + 1e-9)
            clock = time.perf_counter()
            states = [inst.get_state(s) for inst, s in zip(self.instances, states)]
            saved_row[:] = bus.row
            logged = len(self.log)
            stats["state_saving_time"] += time.perf_counter() - clock
            attempts += 1
            if attempts > MAX_STEPS:
                raise SimulationError(f"the error control took more than {MAX_STEPS:,} steps "
                                      f"by t = {t:.4f} s (now {h:.3g} s): loosen the "
                                      "tolerance or raise min_step")
            clock = time.perf_counter()
            try:
                error = self._attempt(t, h, self._weights(h))
            except SimulationError:
                if at_floor:
                    raise
                error = math.inf                   # an FMU refused the step: take it shorter
            if error > 1.0 and not at_floor:
                for inst, state in zip(self.instances, states):
                    inst.set_state(state)
                bus.row[:] = saved_row
                del self.log[logged:]              # what the undone attempt logged
                stats["rejected"] += 1
                rejected = True
                h = max(master.min_step, h * self._factor(error))
                stats["rollback_time"] += time.perf_counter() - clock
                if interrupted:
                    raise KeyboardInterrupt
                continue
            if error > 1.0:
                stats["accepted_above_tolerance"] += 1
            on_grid = t + h >= grid_time * (1.0 - 1e-12)
            t = grid_time if on_grid else t + h
            grid_index += on_grid
            recorder.sample(t, on_grid)
            bus.remember_at(t)
            np.maximum(self.scale, np.abs(bus.row[bus.judged]), out=self.scale)
            stats["accepted"] += 1
            stats["smallest_step"] = min(stats["smallest_step"], h)
            stats["largest_step"] = max(stats["largest_step"], h)
            h = self._next_step(h, error, proposed, rejected)
            rejected = False
            if progress is not None:
                progress(t)
            if interrupted:
                raise KeyboardInterrupt
        for inst, state in zip(self.instances, states):
            if state is not None:
                inst.free_state(state)
        return recorder


@contextlib.contextmanager
def deferred_interrupts():
    """While the block runs, SIGINT (Ctrl-C) only appends to the yielded list, which the
    master checks between steps and turns into KeyboardInterrupt there. Raised at once, the
    interrupt would surface inside an FMU's Python code, which reports it as a model failure.
    Only the main thread can handle signals; elsewhere, and where SIGINT is ignored, nothing
    changes."""
    hits: list[int] = []
    if threading.current_thread() is not threading.main_thread() \
            or signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        yield hits
        return
    previous = signal.signal(signal.SIGINT, lambda signum, frame: hits.append(signum))
    try:
        yield hits
    finally:
        signal.signal(signal.SIGINT, previous)
        if hits:       # an interrupt after the last check still ends the run as one
            raise KeyboardInterrupt


def instantiate(system: System, fmus: dict[str, Path], log: list[LogRecord],
                instances: dict[str, FmuInstance]) -> None:
    """Instantiate every component of ``system`` from its file in ``fmus`` (FMU name -> path)
    into ``instances`` (filled as it goes, so that the caller can free what was created when a
    later one fails), logging into ``log``; instances of one FMU share its unpacked folder. An
    FMI 3.0 FMU gets a :class:`cosim.fmi3.Fmu3Instance`, an FMI 2.0 one an
    :class:`FmuInstance`."""
    from cosim.fmi3 import Fmu3Instance  # here: it builds on FmuInstance

    unpacked = {}
    for comp in system.components:
        if comp.fmu not in unpacked:
            folder = unpack(Path(fmus[comp.fmu]))
            unpacked[comp.fmu] = (folder, read_model_description(folder))
        kind = Fmu3Instance if unpacked[comp.fmu][1].fmiVersion.startswith("3") else FmuInstance
        instances[comp.name] = kind(comp.name, *unpacked[comp.fmu], log)


def unpack(fmu: Path) -> str:
    """Extract ``fmu`` once beside itself, into a folder named after its content, and keep it:
    the Python modules an FMU imports stay cached in this process, so their files must outlive
    the run. Content-addressed folders are never replaced, so concurrent runs cannot race.
    Returns the folder's path.

    Each use checks the folder against its manifest (:data:`MANIFEST`). A damaged or
    incomplete one is left alone (a live process may be using it) and the FMU is extracted
    into the next folder ``.<name>.<digest>.<k>.unpacked``; the highest existing ``k`` is the
    current one."""
    fmu = fmu.resolve()          # fmpy needs an absolute resource URI
    digest = hashlib.sha256(fmu.read_bytes()).hexdigest()[:16]
    k = 0
    while _unpacked_folder(fmu, digest, k + 1).is_dir():
        k += 1
    while True:
        folder = _unpacked_folder(fmu, digest, k)
        made = not folder.is_dir() and _extract(fmu, folder)
        damage = _damage(folder)
        if damage is None:
            return str(folder)
        if made:
            raise OSError(f"{folder}: {damage} right after unpacking {fmu}")
        print(f"{folder} was {damage}: unpacking {fmu.name} again", file=sys.stderr)
        k += 1


def _unpacked_folder(fmu: Path, digest: str, k: int) -> Path:
    """The ``k``-th folder for ``fmu`` of content ``digest``: a later one exists only because
    the one before was found damaged."""
    return fmu.parent / (f".{fmu.stem}.{digest}.{k}.unpacked" if k
                         else f".{fmu.stem}.{digest}.unpacked")


MANIFEST = "cosim_manifest.json"  # in an unpacked folder: relative path -> [size, sha256]


def _extract(fmu: Path, folder: Path) -> bool:
    """Extract ``fmu`` into a new temporary folder, write its manifest last and rename the
    folder to ``folder`` (atomic: ``folder`` appears whole or not at all). False if another
    process created ``folder`` first."""
    tmp = Path(tempfile.mkdtemp(prefix=f"{folder.name}.", dir=fmu.parent))
    try:
        try:
            extract(str(fmu), unzipdir=str(tmp))
            with zipfile.ZipFile(fmu) as z:
                names = [info.filename for info in z.infolist() if not info.is_dir()]
        except (zipfile.BadZipFile, zlib.error, EOFError) as exc:
            raise ValueError(f"{fmu} is not a valid FMU: {exc}") from None
        (tmp / MANIFEST).write_text(json.dumps({n: _file_record(tmp / n) for n in names}))
        try:
            os.rename(tmp, folder)
            return True
        except OSError:
            if folder.is_dir():  # another process was faster: its copy is checked instead
                return False
            raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _file_record(path: Path) -> list:
    """A manifest entry: [size, sha256] of the file ``path``."""
    data = path.read_bytes()
    return [len(data), hashlib.sha256(data).hexdigest()]


def _damage(folder: Path) -> str | None:
    """What is wrong with the unpacked ``folder`` (None: every file of its manifest is there
    with its size and hash; files added later, such as ``__pycache__``, are allowed)."""
    try:
        files = json.loads((folder / MANIFEST).read_text())
        records = [(name, list(record)) for name, record in files.items()]
    except (OSError, ValueError, TypeError, AttributeError):
        return "incomplete (no manifest)"
    for name, record in records:
        try:
            if _file_record(folder / name) != record:
                return f"damaged ({name} changed)"
        except OSError:
            return f"damaged ({name} missing)"
    return None


def _initialise(system: System, instances: dict[str, FmuInstance], bus: Bus,
                stop_time: float) -> None:
    """FMI initialisation, instance by instance in the system's order: before an instance
    leaves initialisation mode it receives the outputs of those that already left it."""
    for comp in system.components:
        inst = instances[comp.name]
        inst.call("setting up the experiment", inst.slave.setupExperiment, None, 0.0, stop_time)
        inst.call("entering initialisation", inst.slave.enterInitializationMode)
        inst.call("setting parameters", inst.set_parameters, comp.parameters)
    for comp in system.components:
        bus.read(comp.name)          # outputs in initialisation mode: the start values
    for comp in system.components:
        bus.write(comp.name)
        inst = instances[comp.name]
        inst.call("initialisation", inst.slave.exitInitializationMode)
        if inst.failed():
            raise SimulationError(f"{inst.name}: initialisation failed: {inst.errors()}")
        bus.read(comp.name)
