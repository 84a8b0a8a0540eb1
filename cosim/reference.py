"""Monolithic reference solver: the co-simulated car as ONE stiff ODE, solved to tight tolerance.

It assembles the physics modules the FMUs wrap (vehicle9dof, four Magic Formula tyres, the
conventional dampers or the HIS network, the manoeuvre signals) without copying their
equations: the tyre and strut forces are evaluated from the current state inside the right-hand
side (no hold), the road rate is the manoeuvre's exact one, and scipy's Radau integrates
the vehicle states plus (HIS) the network states scaled to pascal plus (transient tyres) each
tyre's lagged slips. Inputs with kinks or jumps are
integrated piecewise between their breakpoints; the closed-loop fishhook decision is a
``solve_ivp`` event. See docs/reference.md.
"""
from __future__ import annotations

import math
from dataclasses import fields, replace

import numpy as np
from scipy.integrate import solve_ivp

from cosim.master import communication_points
from cosim.result import Result
from cosim.system import suspension_named, wheelbase
from fmus.conventional_damper.model import DamperParams
from fmus.conventional_damper.model import strut_forces as damper_forces
from fmus.his_hydraulics import model as his
from fmus.manoeuvre.model import (
    WHEELS,
    ClosedLoopDwell,
    ManoeuvreParams,
    breakpoints,
    handwheel_angle,
    next_breakpoint,
    road,
)
from fmus.tyre_mf.model import MagicFormula, TyreParams
from fmus.tyre_mf.tir import DEFAULT_TIR, read_tir
from fmus.vehicle9dof.model import (
    N_STATES,
    OUTPUT_NAMES,
    STATE_INDEX,
    STATE_LIMITS,
    VELOCITIES,
    Vehicle9DOF,
    VehicleInputs,
    VehicleParams,
    static_preloads,
)

RTOL = 1e-8
ATOL_POSITION = 1e-10   # m, rad
ATOL_RATE = 1e-9        # m/s, rad/s
ATOL_PRESSURE = 1.0     # Pa, HIS states scaled by state_scale (4e-4 N of strut force)
# FMU parameters that only steer the FMU's own integrator (accepted and ignored here)
_INTEGRATOR_PARAMETERS = {"max_substep", "max_internal_step"}

class SolverError(RuntimeError):
    """The reference solve failed or diverged (the message names the time)."""


def _params(cls, values: dict | None, what: str):
    """Dataclass ``cls`` from FMU-style parameter values; unknown names are an error."""
    values = {k: v for k, v in (values or {}).items() if k not in _INTEGRATOR_PARAMETERS}
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"{what} parameter {unknown[0]!r} is unknown; expected one of "
                         f"{', '.join(sorted(known))}")
    return cls(**values)


class Car:
    """The whole car as one ODE ``dX/dt = f(t, X)``: the vehicle states (laid out as
    :data:`STATE_INDEX` says), then (HIS) the network states divided by
    :func:`his.state_scale` (pascal units, ``X[his_states]``), then (tyre ``transient``) the
    lagged slips (kappa', alpha') of each wheel in WHEELS order (``X[lag_states]``), which
    start at the slips of the initial state. The manoeuvre's wheelbase is the vehicle's
    (:func:`cosim.system.wheelbase`).

    ``suspension`` is 'his' or 'conventional', ``manoeuvre`` the signals' parameters;
    ``vehicle``, ``tyre`` (``tir_file``, ``transient``) and ``suspension_parameters`` are FMU
    parameter values (the integrator's own are ignored); an unknown name is a one-line
    ValueError."""

    def __init__(self, suspension: str, manoeuvre: ManoeuvreParams, vehicle: dict | None = None,
                 tyre: dict | None = None, suspension_parameters: dict | None = None):
        self.suspension = suspension_named(suspension).name
        self.dwell = None               # fishhook dwell override (closed loop, once decided)
        vp = _params(VehicleParams, vehicle, "vehicle")
        self.manoeuvre = replace(manoeuvre, wheelbase=wheelbase(vehicle))
        tyre = {k: v for k, v in (tyre or {}).items() if k != "side"}   # set per wheel, as
        tp = _params(TyreParams, tyre, "tyre")                          # cosim/system.py does
        props = read_tir(tp.tir_file or DEFAULT_TIR)
        self.tyres = [MagicFormula(props, "left" if w[1] == "l" else "right", tp.transient)
                      for w in WHEELS]
        if suspension == "his":
            self.net = his.build_network(_params(his.HydraulicParams, suspension_parameters,
                                                 "suspension"))
            y0 = his.static_state(self.net)
            static_forces = his.strut_forces(self.net, y0, (0.0,) * 4).tolist()
            self.scale = his.state_scale(self.net)
            self.n = N_STATES + self.net.n
        else:
            self.damper = _params(DamperParams, suspension_parameters, "suspension")
            static_forces = [0.0] * 4
            self.n = N_STATES
        self.his_states = slice(N_STATES, self.n)
        self.lag_states = slice(self.n, self.n + (2 * len(WHEELS) if tp.transient else 0))
        self.n = self.lag_states.stop
        z0, _ = road(self.manoeuvre, 0.0)
        self.vehicle = Vehicle9DOF(vp, static_preloads(vp, static_forces, z0))
        self.x0 = np.zeros(self.n)
        if suspension == "his":
            self.x0[self.his_states] = y0 / self.scale
        if tp.transient:
            k = self.vehicle.tyre_kinematics(self.x0[:N_STATES].tolist(),
                                             VehicleInputs(*self.signals(0.0)))
            self.x0[self.lag_states] = [v for pair in zip(k.kappa, k.alpha) for v in pair]
        # strut compression = S @ vehicle state (the model's strut_motion is linear)
        eye = np.eye(N_STATES)
        self.S = np.array([self.vehicle.strut_motion(e)[0] for e in eye]).T
        self.atol = np.full(self.n, ATOL_POSITION)      # the lagged slips [rad] too
        self.atol[[STATE_INDEX[name] for name in VELOCITIES]] = ATOL_RATE
        self.atol[self.his_states] = ATOL_PRESSURE

    # -- signals and forces ---------------------------------------------------------------------
    def signals(self, t: float) -> tuple[float, list, list]:
        """Handwheel angle [rad], road heights [m] and their exact rates [m/s] at time ``t``
        [s]."""
        z, zdot = road(self.manoeuvre, t)
        return handwheel_angle(self.manoeuvre, t, self.dwell), z, zdot

    def _strut_forces(self, x, y):
        disp, vel = self.vehicle.strut_motion(x)
        if y is None:
            return tuple(damper_forces(self.damper, vel)), disp
        return tuple(his.strut_forces(self.net, y, disp).tolist()), disp

    def _inputs(self, x, swa, z, zdot, strut, lagged=None) -> VehicleInputs:
        """Vehicle inputs with the tyre forces of the current state: of the slips of ``x``, or
        of the ``lagged`` ones (transient tyres)."""
        inp = VehicleInputs(swa, tuple(z), tuple(zdot), strut)
        k = self.vehicle.tyre_kinematics(x, inp)
        kappa, alpha = (k.kappa, k.alpha) if lagged is None else zip(*lagged)
        f = [tyre.forces(*args) for tyre, args in zip(self.tyres, zip(k.Fz, kappa, alpha,
                                                                          k.gamma, k.Vx))]
        fx, fy, mz = zip(*f)
        return VehicleInputs(swa, tuple(z), tuple(zdot), strut, fx, fy, mz)

    def _lag_rhs(self, x, lagged, signals) -> np.ndarray:
        """d(kappa', alpha')/dt of each wheel's ``lagged`` slips at vehicle state ``x``."""
        k = self.vehicle.tyre_kinematics(x, VehicleInputs(*signals))
        return np.array([v for tyre, lag, args in zip(self.tyres, lagged, zip(
            k.Fz, k.kappa, k.alpha, k.gamma, k.Vx)) for v in tyre.lag_derivatives(lag, *args)])

    def _split(self, X):
        """The vehicle state (list), the HIS network state [its units] or None, and the lagged
        slips (a (kappa', alpha') pair per wheel) or None, of ``X``."""
        x = X[:N_STATES].tolist()
        y = X[self.his_states] * self.scale if self.suspension == "his" else None
        lag = X[self.lag_states].tolist()
        return x, y, (list(zip(lag[::2], lag[1::2])) if lag else None)

    def rhs(self, t: float, X: np.ndarray) -> np.ndarray:
        """dX/dt at time ``t`` [s] and state ``X`` (laid out as the class says)."""
        x, y, lagged = self._split(X)
        signals = self.signals(t)
        strut, disp = self._strut_forces(x, y)
        parts = [self._vehicle_rhs(x, y, signals, strut, lagged)]
        if y is not None:
            parts.append(his.derivatives(self.net, y, disp) / self.scale)
        if lagged is not None:
            parts.append(self._lag_rhs(x, lagged, signals))
        return np.concatenate(parts) if len(parts) > 1 else parts[0]

    def _vehicle_rhs(self, x, y, signals, strut=None, lagged=None):
        """Vehicle derivative; strut forces from the state unless given."""
        if strut is None:
            strut, _ = self._strut_forces(x, y)
        return np.array(self.vehicle.derivatives(x, self._inputs(x, *signals, strut, lagged)))

    def jac(self, t: float, X: np.ndarray, central: bool = False) -> np.ndarray:
        """df/dX at (``t``, ``X``): the vehicle and lagged-slip blocks by finite differences
        (tyres and strut forces included; ``central`` ones for the modal analysis, forward
        ones for the solver), the network blocks from the analytic HIS Jacobians (the slips
        do not depend on the network)."""
        x, y, lagged = self._split(X)
        signals = self.signals(t)
        J = np.zeros((self.n, self.n))
        rows = np.r_[0:N_STATES, self.lag_states]

        def f(xv, lag):
            dx = self._vehicle_rhs(xv, y, signals, None, lag)
            return dx if lag is None else np.concatenate((dx, self._lag_rhs(xv, lag, signals)))

        def perturbed(j, h):
            if j < N_STATES:
                xp = list(x)
                xp[j] += h
                return xp, lagged
            lag = [list(pair) for pair in lagged]
            lag[(j - N_STATES) // 2][(j - N_STATES) % 2] += h
            return x, lag

        f0 = None if central else f(x, lagged)
        for j, col in enumerate(rows):
            h = 1e-7 * max(1.0, abs(X[col]))
            fp = f(*perturbed(j, h))
            J[rows, col] = (fp - f(*perturbed(j, -h))) / (2.0 * h) if central else (fp - f0) / h
        if y is None:
            return J
        net, s, his_states = self.net, self.scale, self.his_states
        disp = (self.S @ X[:N_STATES]).tolist()
        # vehicle <- strut forces: derivatives are linear in them (unit columns are exact)
        strut0, _ = self._strut_forces(x, y)
        base = self._vehicle_rhs(x, y, signals, strut0, lagged)
        dveh_dF = np.empty((N_STATES, 4))
        for i in range(4):
            strut = list(strut0)
            strut[i] += 1.0
            dveh_dF[:, i] = self._vehicle_rhs(x, y, signals, tuple(strut), lagged) - base
        _, dp, _ = his.node_pressures(net, y, disp)
        dF_dw = np.zeros((4, net.n))
        dF_dw[:, :net.N] = net.Fm * (dp * s[:net.N])[None, :]
        J[:N_STATES, his_states] = dveh_dF @ dF_dw
        J[his_states, :N_STATES] = (his.jacobian_strut(net, y, disp) @ self.S) / s[:, None]
        J[his_states, his_states] = his.jacobian(net, y, disp) * (s[None, :] / s[:, None])
        return J

    # -- checks and outputs ---------------------------------------------------------------------
    def margins(self, X: np.ndarray) -> list[float]:
        """Relative distance of each divergence check from its limit at the state ``X``
        (negative: past it): the vehicle FMU's state limits, and for the HIS the strut strokes,
        the gas volumes and the highest pressure."""
        out = [1.0 - abs(X[i]) / limit for i, _, limit in STATE_LIMITS]
        if self.suspension == "his":
            net, y = self.net, X[self.his_states] * self.scale
            disp = self.S @ X[:N_STATES]
            out += (1.0 - np.abs(disp) / (net.params.stroke / 2.0)).tolist()
            out += ((net.Vp - y[net.NL:net.N]) / net.Vg0).tolist()
            p, _, _ = his.node_pressures(net, y, disp.tolist())
            out.append(1.0 - p.max() / net.params.max_pressure)
        return out

    def describe(self, X: np.ndarray) -> str:
        """The check of :meth:`margins` closest to (or past) its limit, as text."""
        margins = self.margins(X)
        k = int(np.argmin(margins))
        if k < len(STATE_LIMITS):
            i, name, limit = STATE_LIMITS[k]
            return f"{name} = {X[i]:.6g} (limit +-{limit:g})"
        k -= len(STATE_LIMITS)
        net = self.net
        if k < 4:
            c = (self.S @ X[:N_STATES])[k]
            return (f"strut {WHEELS[k]} compression {c:.6g} m reached its end stop "
                    f"(+-{net.params.stroke / 2.0:g} m)")
        if k < 6:
            return f"accumulator {k - 3} has no gas volume left"
        return f"a pressure exceeds max_pressure = {net.params.max_pressure:g} Pa"

    def columns(self) -> list[str]:
        """The names of the outputs of :meth:`output_row`, as the co-simulation records them
        (``<instance>.<variable>``)."""
        cols = ["manoeuvre.steering_wheel_angle", "manoeuvre.next_breakpoint"]
        cols += [f"manoeuvre.{q}_{w}" for w in WHEELS for q in ("road_z", "road_zdot")]
        cols += [f"suspension.strut_force_{w}" for w in WHEELS]
        if self.suspension == "his":
            cols += [f"suspension.p_{side}_{w}" for w in WHEELS for side in ("top", "bottom")]
            cols += [f"suspension.{q}_{k}" for k in (1, 2)
                     for q in ("p_accumulator", "gas_volume", "Q_accumulator")]
            cols.append("suspension.cavitated")
        cols += [f"tyre_{w}.{q}" for w in WHEELS for q in ("Fx", "Fy", "Mz")]
        return cols + [f"vehicle.{n}" for n in OUTPUT_NAMES]

    def output_row(self, t: float, X: np.ndarray, cavitated: bool,
                   start: tuple[np.ndarray, float] | None = None) -> tuple[list, bool]:
        """Every output of :meth:`columns` at (``t``, ``X``), and the HIS cavitation flag:
        ``cavitated`` (the flag so far) latches it. ``start`` = (the state one sample
        earlier, the time since): the step-mean accelerations are taken over that interval,
        as the co-simulation's over its step (None: the instantaneous ones)."""
        x, y, lagged = self._split(X)
        swa, z, zdot = self.signals(t)
        strut, disp = self._strut_forces(x, y)
        inp = self._inputs(x, swa, z, zdot, strut, lagged)
        row = [swa, next_breakpoint(self.manoeuvre, t, self.dwell)]
        row += [v for pair in zip(z, zdot) for v in pair] + list(strut)
        if y is not None:
            out = his.outputs(self.net, y, disp)
            row += [out[f"p_{side}_{w}"] for w in WHEELS for side in ("top", "bottom")]
            row += [out[f"{q}_{k}"] for k in (1, 2)
                    for q in ("p_accumulator", "gas_volume", "Q_accumulator")]
            plin = his.node_pressures(self.net, y, disp)[2]
            cavitated = cavitated or bool(plin.min() <= self.net.params.vapour_pressure)
            row.append(1.0 if cavitated else 0.0)
        row += [v for f in zip(inp.Fx, inp.Fy, inp.Mz) for v in f]
        if start is not None:
            start = (self._split(start[0])[0], start[1])
        return row + list(self.vehicle.output_values(x, inp, start)), cavitated


def reference_run(scenario, suspension: str, vehicle: dict | None = None,
                  tyre: dict | None = None, suspension_parameters: dict | None = None,
                  sample_step: float = 1e-3, times: np.ndarray | None = None) -> Result:
    """Solve ``scenario`` on the car with ``suspension`` ('his' or 'conventional') and sample
    every output at ``times`` [s] (a co-simulation's communication points), or where not
    given at the communication points for the fixed step ``sample_step`` [s] (0, h, 2h, ...
    and the stop time), with the co-simulation's column names.

    ``vehicle``, ``tyre`` (``tir_file``, ``transient``) and ``suspension_parameters`` are FMU
    parameter values, as for :func:`cosim.run.run_scenario`; the scenario's vehicle settings
    take precedence. A one-line ValueError for a step or stop time that is not positive, a
    SolverError when the solve fails or diverges. :func:`reference_solution` gives the
    solution itself (its true peaks: :meth:`ReferenceSolution.dense`)."""
    if times is None:
        if not (sample_step > 0.0 and math.isfinite(sample_step)):
            raise ValueError(f"sample_step = {sample_step!r} s must be a positive number")
        times = communication_points(scenario.stop_time, sample_step)
    return reference_solution(scenario, suspension, vehicle, tyre,
                              suspension_parameters).sample(times)


# The dense output is sampled at every step the reference solver took and between them, at
# most DENSE_SPACING apart but at most DENSE_POINTS per solver step: fine where the solution
# changes fast (the solver steps are microseconds in a cavitation spike), sparse elsewhere.
DENSE_SPACING = 5e-5     # s
DENSE_POINTS = 4


class ReferenceSolution:
    """The reference's dense solution of one run: :meth:`sample` it anywhere in [0, stop],
    :meth:`dense` finely enough to resolve its spikes (the true peaks)."""

    def __init__(self, car: Car, pieces: list[tuple[float, float, object]]):
        self.car, self.pieces = car, pieces
        self.stop = pieces[-1][1]

    def sample(self, times) -> Result:
        """Every output at ``times`` [s] (increasing, within [0, stop])."""
        times = np.asarray(times, dtype=float)
        states = np.empty((len(times), self.car.n))
        for t0, t1, sol in self.pieces:
            mask = (times >= t0) & (times <= t1)
            states[mask] = sol(times[mask]).T
        rows, cavitated, start = [], False, None
        for k, (t, X) in enumerate(zip(times.tolist(), states)):
            row, cavitated = self.car.output_row(t, X, cavitated, start)
            rows.append(row)
            start = (X, times[k + 1] - t) if k + 1 < len(times) else None
        return Result(times, self.car.columns(), np.array(rows))

    def dense(self) -> Result:
        """Every output at the solver's own steps and between them (:data:`DENSE_SPACING`,
        :data:`DENSE_POINTS`): its peaks are the solution's true peaks."""
        times = []
        for _, _, sol in self.pieces:
            ts = np.asarray(sol.ts)
            parts = np.clip(np.ceil(np.diff(ts) / DENSE_SPACING), 1, DENSE_POINTS).astype(int)
            times += [np.linspace(a, b, k, endpoint=False) for a, b, k in
                      zip(ts[:-1], ts[1:], parts)]
        times.append([self.stop])
        return self.sample(np.unique(np.concatenate(times)))


def reference_solution(scenario, suspension: str, vehicle: dict | None = None,
                       tyre: dict | None = None,
                       suspension_parameters: dict | None = None) -> ReferenceSolution:
    """The reference's solution of ``scenario`` on the car with ``suspension`` (arguments and
    errors as :func:`reference_run`)."""
    stop = scenario.stop_time
    if not (stop > 0.0 and math.isfinite(stop)):
        raise ValueError(f"stop_time = {stop!r} s must be a positive number")
    car = Car(suspension, scenario.manoeuvre,
              {**(vehicle or {}), **scenario.vehicle_parameters()}, tyre, suspension_parameters)
    return ReferenceSolution(car, list(_solve(car, stop)))


def _segment(car: Car, t0: float, t1: float, X0: np.ndarray, events=()):
    """One solve_ivp call over [t0, t1] with the divergence check as a terminal event."""
    def diverged(t, X):
        return min(car.margins(X))
    diverged.terminal = True
    sol = solve_ivp(car.rhs, (t0, t1), X0, method="Radau", rtol=RTOL, atol=car.atol,
                    jac=car.jac, dense_output=True, events=(diverged, *events))
    if sol.status == 1 and sol.t_events[0].size:
        raise SolverError(f"the reference solve diverged at t = {sol.t_events[0][0]:.4f} s: "
                          f"{car.describe(sol.y_events[0][0])}")
    if sol.status < 0:
        raise SolverError(f"the reference solve failed at t = {sol.t[-1]:.4f} s: {sol.message}")
    return sol


def _solve(car: Car, stop: float):
    """Yield (t0, t1, dense solution) pieces from 0 to ``stop``, split at the breakpoints; in
    the closed-loop fishhook the dwell ends at a roll-rate event (at the latest after
    ``dwell``), then the remaining breakpoints follow from the decided dwell."""
    m = car.manoeuvre
    decide_at = None
    if m.scenario == "fishhook_closed_loop":
        decide_at = ClosedLoopDwell(m).peak_time
        car.dwell = m.dwell            # the handwheel holds its first peak until the decision
        sign = math.copysign(1.0, m.handwheel_amplitude)

        def slow(t, X):
            return sign * X[STATE_INDEX["phi_dot"]] - m.roll_rate_threshold
        slow.terminal, slow.direction = True, -1.0
    cuts = breakpoints(m, 0.0 if decide_at is not None else None)
    t0, X = 0.0, car.x0
    while t0 < stop:
        if decide_at is not None and t0 >= decide_at:
            t_end = t0
            if slow(t0, X) >= 0.0:
                sol = _segment(car, t0, min(stop, decide_at + m.dwell), X, (slow,))
                t_end, X = sol.t[-1], sol.y[:, -1]
                yield t0, t_end, sol.sol
            car.dwell = min(t_end - decide_at, m.dwell)
            decide_at = None
            cuts = breakpoints(m, car.dwell)
        else:
            t1 = min([t for t in cuts if t > t0 + 1e-12] + [stop])
            if decide_at is not None:
                t1 = min(t1, decide_at)
            sol = _segment(car, t0, t1, X)
            t_end, X = sol.t[-1], sol.y[:, -1]
            yield t0, t_end, sol.sol
        t0 = t_end
