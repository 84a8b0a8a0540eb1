"""Nine-DOF full-car model of the paper (Section 2.1), derived in docs/model.md.

Axes ISO 8855 (x forward, y left, z up); wheels ``fl, fr, rl, rr``. Degrees of freedom: lateral
motion, bounce ``Zs``, roll ``phi`` (about the roll axis at ``hra``), pitch ``theta``, yaw and the
four unsprung vertical displacements, at constant forward speed ``u0``, with the earth-fixed
position and heading (ISO 8855 earth axes) integrated beside them. The state vector (19 floats,
layout in :data:`STATE_NAMES`) is zero at static equilibrium. Derivatives are written with
scalar ``math`` because one FMU step evaluates them several times.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from fmus.declarations import interval, out_of_range, param, validate

WHEELS = ("fl", "fr", "rl", "rr")


class State(NamedTuple):
    """A state vector by name (the static equilibrium is all zeros). The derivative of a state
    vector has the same layout: its ``phi_dot`` is the roll acceleration."""

    X: float            # earth-fixed longitudinal position of the reference point [m] (roll
    #                     axis below the CG; dX/dt = u0 cos psi - v sin psi)
    Y: float            # earth-fixed lateral position of the reference point [m]
    Zs: float           # CG vertical displacement [m]
    Zu_fl: float        # unsprung vertical displacement [m], per wheel
    Zu_fr: float
    Zu_rl: float
    Zu_rr: float
    phi: float          # roll [rad]
    theta: float        # pitch [rad]
    psi: float          # yaw [rad]
    v: float            # lateral velocity of the reference point in the vehicle frame [m/s]
    Zs_dot: float       # then the time derivatives of the positions
    Zu_dot_fl: float
    Zu_dot_fr: float
    Zu_dot_rl: float
    Zu_dot_rr: float
    phi_dot: float
    theta_dot: float
    r: float            # yaw rate [rad/s]


STATE_NAMES = State._fields
"""The layout of a state vector. The derivative function and :meth:`Vehicle9DOF.strut_motion`
unpack a state under exactly these names (fastest; tests/test_vehicle_model.py checks it);
other code reads a state through :class:`State` or :data:`STATE_INDEX`."""
STATE_INDEX = {name: i for i, name in enumerate(STATE_NAMES)}
"""Position of each named state in a state vector."""
N_STATES = len(STATE_NAMES)
VELOCITIES = {"v": "lateral", "Zs_dot": "bounce",
              **{f"Zu_dot_{w}": f"wheel_{w}" for w in WHEELS},
              "phi_dot": "roll", "theta_dot": "pitch", "r": "yaw"}
"""The velocity states, each with the coordinate it moves (the other states are positions and
angles, in the same order)."""

BODY_OUTPUTS = ("roll", "roll_rate", "roll_accel", "pitch", "pitch_rate", "pitch_accel", "bounce",
                "bounce_accel", "yaw_rate", "lateral_accel", "lateral_accel_roll_axis",
                "lateral_velocity", "rcf")
WHEEL_OUTPUTS = ("strut_displacement", "strut_velocity", "stop_force", "Fz", "alpha", "kappa",
                 "gamma", "Vx")
KINEMATIC_OUTPUT_NAMES = tuple(f"{q}_{w}" for q in WHEEL_OUTPUTS for w in WHEELS)
"""Outputs of the state, the steering and the road only (:meth:`Vehicle9DOF.kinematic_outputs`)."""
POSITION_OUTPUTS = ("yaw_angle", "x_global", "y_global")
"""The earth-fixed heading and CG position, outputs of the state alone
(:meth:`Vehicle9DOF.position_outputs`)."""
STEP_MEAN_OUTPUTS = (("bounce_accel_mean", "Zs_dot", "bounce_accel"),
                     ("roll_accel_mean", "phi_dot", "roll_accel"),
                     ("pitch_accel_mean", "theta_dot", "pitch_accel"))
"""(output, its rate state, the instantaneous acceleration it averages): the body's mean
accelerations over the last communication step, the change of the rate over the step divided
by its length (:func:`step_mean_accelerations`). They are what a sampled record should be
weighted with (ride metrics): the instantaneous accelerations at a communication point are
computed from the inputs held there, and a held strut force of a stiff fluid network is not
the force that acted over the step (docs/ride.md)."""
STEP_MEAN_NAMES = tuple(m[0] for m in STEP_MEAN_OUTPUTS)
OUTPUT_NAMES = BODY_OUTPUTS + KINEMATIC_OUTPUT_NAMES + POSITION_OUTPUTS + STEP_MEAN_NAMES
"""Order of the values returned by :meth:`Vehicle9DOF.output_values`."""
_MEAN_RATES = tuple(STATE_INDEX[m[1]] for m in STEP_MEAN_OUTPUTS)
_MEAN_OF = tuple(BODY_OUTPUTS.index(m[2]) for m in STEP_MEAN_OUTPUTS)


class StateLimit(NamedTuple):
    """A state beyond ``limit`` counts as diverged (FMU and reference); it is reported as
    ``name``."""

    index: int          # position in the state vector (STATE_INDEX)
    name: str
    limit: float


STATE_LIMITS = tuple(StateLimit(STATE_INDEX[state], name, limit) for state, name, limit in (
    ("phi", "roll", 1.0), ("theta", "pitch", 1.0), ("Zs", "bounce", 1.0), ("Zu_fl", "Zu_fl", 1.0),
    ("Zu_fr", "Zu_fr", 1.0), ("Zu_rl", "Zu_rl", 1.0), ("Zu_rr", "Zu_rr", 1.0),
    ("v", "lateral_velocity", 50.0), ("r", "yaw_rate", 20.0)))
MAX_STOP_SUBSTEPS = 1000
"""The most parts :meth:`Vehicle9DOF.stop_substeps` splits one RK4 step into."""


@dataclass(frozen=True)
class VehicleParams:
    """Paper Table 1 (defaults) plus the run settings of NOTES.md; SI units.

    ``roll_steer_coefficient`` is c_dphi (rear steer = c_dphi * roll) and ``camber_coefficient``
    is c_gphi (inclination = c_gphi * roll); Table 1 swaps their descriptions (NOTES.md).
    ``tyre_damping`` is an assumption (the paper gives none), and so are the bump and rebound
    stops (``*_stop_clearance``, ``stop_*``, docs/model.md section 3): the paper has none.
    Checked when made: a one-line ValueError for a value out of its range or an ``Ixz`` that
    leaves the inertia not positive definite."""

    sprung_mass: float = param(1350.0, "kg", "Sprung mass M_s", low=0.0, high=1e5, low_open=True)
    unsprung_mass: float = param(42.0, "kg", "Unsprung mass M_u of each wheel station", low=0.0,
                                 high=1e4, low_open=True)
    Ixx: float = param(380.0, "kg.m2", "Sprung-mass roll inertia about the x axis through its CG",
                       low=0.0, high=1e6, low_open=True)
    Iyy: float = param(1000.0, "kg.m2", "Sprung-mass pitch inertia about the y axis through its "
                       "CG", low=0.0, high=1e6, low_open=True)
    Izz: float = param(2240.0, "kg.m2", "Sprung-mass yaw inertia about the z axis through its CG",
                       low=0.0, high=1e6, low_open=True)
    Ixz: float = param(0.0, "kg.m2", "Sprung-mass product of inertia (integral of x z dm); "
                       "|Ixz| < sqrt(Ixx Izz)", low=-1e6, high=1e6)
    Izz_unsprung: float = param(1.0, "kg.m2", "Yaw inertia of each unsprung mass about its own "
                                "CG", low=0.0, high=1e4)
    a: float = param(1.253, "m", "Distance from the sprung-mass CG to the front axle", low=0.0,
                     high=10.0, low_open=True)
    b: float = param(1.508, "m", "Distance from the sprung-mass CG to the rear axle", low=0.0,
                     high=10.0, low_open=True)
    tf: float = param(0.75, "m", "Half track at the front", low=0.0, high=5.0, low_open=True)
    tr: float = param(0.75, "m", "Half track at the rear", low=0.0, high=5.0, low_open=True)
    hs: float = param(0.33, "m", "Height of the sprung-mass CG above the roll axis", low=0.0,
                      high=5.0)
    hra: float = param(0.30, "m", "Height of the roll axis above the ground", low=-1.0, high=5.0)
    spring_stiffness: float = param(20e3, "N/m", "Suspension spring stiffness K_s of each strut",
                                    low=0.0, high=1e7, low_open=True)
    tyre_stiffness: float = param(200e3, "N/m", "Tyre vertical stiffness K_t", low=0.0, high=1e8,
                                  low_open=True)
    arb_front: float = param(50e3, "N.m/rad", "Front anti-roll bar stiffness", low=0.0, high=1e7)
    arb_rear: float = param(20e3, "N.m/rad", "Rear anti-roll bar stiffness", low=0.0, high=1e7)
    roll_steer_coefficient: float = param(0.07, "1", "c_dphi: rear steer angle per roll angle "
                                          "(understeering)", low=-1.0, high=1.0)
    camber_coefficient: float = param(0.8, "1", "c_gphi: wheel inclination angle per roll angle",
                                      low=-5.0, high=5.0)
    forward_speed: float = param(75.0 / 3.6, "m/s", "Constant forward speed u0", low=0.0,
                                 high=100.0, low_open=True)
    steering_ratio: float = param(16.0, "1", "Handwheel angle / front road-wheel angle", low=0.0,
                                  high=1000.0, low_open=True)
    tyre_damping: float = param(100.0, "N.s/m", "Tyre vertical damping C_t (assumption; the "
                                "paper gives none)", low=0.0, high=1e6)
    gravity: float = param(9.81, "m/s2", "Gravitational acceleration", low=0.0, high=100.0)
    bump_stop_clearance: float = param(0.065, "m", "Free strut compression from the static "
                                       "position to the bump stop", low=0.0, high=1.0,
                                       low_open=True)
    rebound_stop_clearance: float = param(0.065, "m", "Free strut extension from the static "
                                          "position to the rebound stop", low=0.0, high=1.0,
                                          low_open=True)
    stop_stiffness: float = param(1e6, "N/m", "Initial rate k of the bump and rebound stops "
                                  "(0 = no stops)", low=0.0, high=1e9)
    stop_progression: float = param(0.001, "m", "Stop deflection d_p at which the stop force is "
                                    "twice k d", low=0.0, high=1.0, low_open=True)
    stop_damping: float = param(0.3, "s/m", "Hunt-Crossley damping factor alpha of the stops",
                                low=0.0, high=100.0)
    aligning_moment_in_yaw: bool = param(True, "", "Whether the tyres' aligning moments Mz "
                                         "enter the yaw equation (False: tyre forces only)")

    def __post_init__(self):
        validate(self)
        limit = math.sqrt(self.Ixx * self.Izz)
        if not abs(self.Ixz) < limit:
            raise out_of_range("Ixz", self.Ixz, "kg.m2", interval(-limit, limit, True, True),
                               "inertia must be positive definite")

    def wheel_positions(self) -> tuple[tuple[float, float], ...]:
        """(x, y) [m] of each wheel station relative to the CG, in WHEELS order."""
        return ((self.a, self.tf), (self.a, -self.tf), (-self.b, self.tr), (-self.b, -self.tr))

    @property
    def total_mass(self) -> float:
        """Sprung plus the four unsprung masses [kg]."""
        return self.sprung_mass + 4.0 * self.unsprung_mass


@dataclass(frozen=True)
class Preloads:
    """Static reference: spring preload per strut [N] and tyre deflection per wheel [m], in
    WHEELS order; a ValueError unless each is 4 finite numbers."""

    spring: tuple[float, float, float, float]
    tyre_deflection: tuple[float, float, float, float]

    def __post_init__(self):
        for name in ("spring", "tyre_deflection"):
            values = getattr(self, name)
            if len(values) != 4 or not all(math.isfinite(v) for v in values):
                raise ValueError(f"preload {name} = {values!r} must be 4 finite numbers")


def static_corner_loads(params: VehicleParams) -> tuple[float, float, float, float]:
    """Static sprung load carried at each wheel station [N] of the car ``params`` (CG on the
    centre line), in WHEELS order."""
    length = params.a + params.b
    front = params.sprung_mass * params.gravity * params.b / (2.0 * length)
    rear = params.sprung_mass * params.gravity * params.a / (2.0 * length)
    return (front, front, rear, rear)


def static_preloads(params: VehicleParams, static_strut_forces=(0.0,) * 4,
                    road_z=(0.0,) * 4) -> Preloads:
    """Preloads that make the zero state of the car ``params`` an exact equilibrium: spring +
    strut force (``static_strut_forces`` [N], the suspension's at rest) carry each corner's
    sprung load, the tyre carries sprung + unsprung load at the road heights ``road_z`` [m]."""
    loads = static_corner_loads(params)
    spring = tuple(w - f for w, f in zip(loads, static_strut_forces))
    unsprung = params.unsprung_mass * params.gravity
    tyre = tuple((w + unsprung) / params.tyre_stiffness - z for w, z in zip(loads, road_z))
    return Preloads(spring, tyre)


def steady_roll_gradient(p: VehicleParams) -> float:
    """Steady roll per lateral acceleration [rad/(m/s^2)] of the same model at small a_y:
    suspension roll stiffness in series with the tyres, plus geometric transfer (docs/model.md,
    section 7)."""
    length = p.a + p.b
    num, den = p.sprung_mass * p.hs, -p.sprung_mass * p.gravity * p.hs
    for t, arb, share in ((p.tf, p.arb_front, p.b), (p.tr, p.arb_rear, p.a)):
        k_susp = 2.0 * p.spring_stiffness * t * t + arb
        k_tyre = 2.0 * p.tyre_stiffness * t * t
        axle_mass = p.sprung_mass * share / length + 2.0 * p.unsprung_mass
        num += p.hra * axle_mass * k_susp / (k_susp + k_tyre)
        den += k_susp * k_tyre / (k_susp + k_tyre)
    return num / den


class VehicleInputs(NamedTuple):
    """Inputs held over a step: handwheel angle [rad]; per wheel (WHEELS order) road height [m]
    and its rate [m/s], strut force [N] (positive pushes body and wheel apart), tyre forces
    Fx, Fy [N] and moment Mz [N m] in the wheel frame (ISO-W)."""

    steering_wheel_angle: float = 0.0
    road_z: tuple = (0.0,) * 4
    road_zdot: tuple = (0.0,) * 4
    strut_force: tuple = (0.0,) * 4
    Fx: tuple = (0.0,) * 4
    Fy: tuple = (0.0,) * 4
    Mz: tuple = (0.0,) * 4


class TyreKinematics(NamedTuple):
    """Per-wheel tyre inputs (WHEELS order): slip angle alpha = atan(Vcy/|Vcx|) [rad], slip
    ratio kappa (always 0) [1], inclination gamma [rad], contact longitudinal speed Vx [m/s],
    load Fz [N]."""

    alpha: tuple
    kappa: tuple
    gamma: tuple
    Vx: tuple
    Fz: tuple


class _Stops(NamedTuple):
    """Bump and rebound stops: clearances as strut compressions (rebound < 0) [m], initial rate
    k [N/m], 1/d_p^2 [1/m2] and the Hunt-Crossley factor alpha [s/m]."""

    bump: float
    rebound: float
    k: float
    inv_dp2: float
    alpha: float


class _Constants(NamedTuple):
    """The derivative function's constants of one parameter set, by name: it unpacks them
    (a plain tuple) under exactly these names (tests/test_vehicle_model.py checks the order).
    s<i>, d<i>: spring preload and tyre deflection at wheel i (WHEELS order); geo_*: geometric
    load transfer per N of axle force; c_*: gyroscopic coefficients of the rotating-frame Euler
    equations."""

    a: float
    b: float
    tf: float
    tr: float
    g: float
    ks: float
    kt: float
    ct: float
    s1: float
    s2: float
    s3: float
    s4: float
    d1: float
    d2: float
    d3: float
    d4: float
    k_arb_f: float
    k_arb_r: float
    geo_f: float
    geo_r: float
    inv_mu: float
    inv_ms: float
    inv_iyy: float
    inv_ratio: float
    c_dphi: float
    u0: float
    ms_hs: float
    ixz: float
    mass: float
    mu_ab: float
    ix_ra: float
    iz_tot: float
    c_roll_thr: float
    c_roll_rr: float
    c_pitch_phr: float
    c_izx: float
    c_iyz: float
    bump: float         # the stops' clearances (_Stops)
    rebound: float
    mz_in_yaw: bool     # aligning_moment_in_yaw


def initial_state() -> list[float]:
    """The static-equilibrium state (all motion zero). Any sequence of 19 floats, a numpy array
    included, is accepted as a state; a list is fastest for the scalar derivative."""
    return [0.0] * N_STATES


class Vehicle9DOF:
    """The equations of motion (docs/model.md) with the constants of one parameter set
    ``params`` and its static ``preloads`` (:func:`static_preloads`) precomputed. States are
    any sequence of 19 floats; derivatives come back as a list."""

    def __init__(self, params: VehicleParams, preloads: Preloads):
        p = params
        self.params = p
        self.preloads = preloads
        ms, mu, hs = p.sprung_mass, p.unsprung_mass, p.hs
        self.mass = p.total_mass
        self.ms_hs = ms * hs
        self.mu_ab = 2.0 * mu * (p.a - p.b)  # first moment of the unsprung masses about the CG
        self.ix_ra = p.Ixx + ms * hs * hs  # roll inertia about the roll axis
        self.iz_tot = (p.Izz + 4.0 * p.Izz_unsprung
                       + 2.0 * mu * (p.a ** 2 + p.b ** 2 + p.tf ** 2 + p.tr ** 2))
        self.k_arb_f = p.arb_front / (4.0 * p.tf ** 2)  # ARB as spring on left-right compression
        self.k_arb_r = p.arb_rear / (4.0 * p.tr ** 2)
        self.pos = p.wheel_positions()
        # Plain tuples of the named structures: CPython unpacks an exact tuple fastest, and the
        # methods below unpack them under the structures' field names.
        stops = _Stops(bump=p.bump_stop_clearance, rebound=-p.rebound_stop_clearance,
                       k=p.stop_stiffness, inv_dp2=p.stop_progression ** -2, alpha=p.stop_damping)
        self._stop = tuple(stops)
        self._inv_mu = 1.0 / mu
        self._c = tuple(_Constants(
            a=p.a, b=p.b, tf=p.tf, tr=p.tr, g=p.gravity, ks=p.spring_stiffness,
            kt=p.tyre_stiffness, ct=p.tyre_damping,
            s1=preloads.spring[0], s2=preloads.spring[1], s3=preloads.spring[2],
            s4=preloads.spring[3],
            d1=preloads.tyre_deflection[0], d2=preloads.tyre_deflection[1],
            d3=preloads.tyre_deflection[2], d4=preloads.tyre_deflection[3],
            k_arb_f=self.k_arb_f, k_arb_r=self.k_arb_r,
            geo_f=p.hra / (2.0 * p.tf), geo_r=p.hra / (2.0 * p.tr),
            inv_mu=1.0 / mu, inv_ms=1.0 / ms, inv_iyy=1.0 / p.Iyy, inv_ratio=1.0 / p.steering_ratio,
            c_dphi=p.roll_steer_coefficient, u0=p.forward_speed, ms_hs=self.ms_hs, ixz=p.Ixz,
            mass=self.mass, mu_ab=self.mu_ab, ix_ra=self.ix_ra, iz_tot=self.iz_tot,
            c_roll_thr=p.Izz - p.Ixx - p.Iyy, c_roll_rr=ms * hs * hs - p.Izz + p.Iyy,
            c_pitch_phr=p.Ixx + p.Iyy - p.Izz, c_izx=p.Izz - p.Ixx, c_iyz=p.Iyy - p.Izz,
            bump=stops.bump, rebound=stops.rebound, mz_in_yaw=p.aligning_moment_in_yaw,
        ))

    def derivatives(self, x, inp: VehicleInputs) -> list[float]:
        """State derivative for state ``x`` and inputs ``inp``, in the layout of
        :data:`STATE_NAMES`."""
        (a, b, tf, tr, g, ks, kt, ct, s1, s2, s3, s4, d1, d2, d3, d4, k_arb_f, k_arb_r, geo_f,
         geo_r, inv_mu, inv_ms, inv_iyy, inv_ratio, c_dphi, u0, ms_hs, ixz, mass, mu_ab, ix_ra,
         iz_tot, c_roll_thr, c_roll_rr, c_pitch_phr, c_izx, c_iyz, bump, rebound,
         mz_in_yaw) = self._c
        (_, _, Zs, Zu_fl, Zu_fr, Zu_rl, Zu_rr, phi, theta, psi, v, Zs_dot, Zu_dot_fl, Zu_dot_fr,
         Zu_dot_rl, Zu_dot_rr, phi_dot, theta_dot, r) = x
        # Strut compression (wheel minus body point; positive when they approach).
        zf = Zs - a * theta
        zr = Zs + b * theta
        c1 = Zu_fl - zf - tf * phi
        c2 = Zu_fr - zf + tf * phi
        c3 = Zu_rl - zr - tr * phi
        c4 = Zu_rr - zr + tr * phi
        # Suspension force per corner (pushes the body up and the wheel down).
        e1, e2, e3, e4 = inp.strut_force
        arb_f = k_arb_f * (c1 - c2)
        arb_r = k_arb_r * (c3 - c4)
        f1 = s1 + ks * c1 + e1 + arb_f
        f2 = s2 + ks * c2 + e2 - arb_f
        f3 = s3 + ks * c3 + e3 + arb_r
        f4 = s4 + ks * c4 + e4 - arb_r
        if not (rebound < c1 < bump and rebound < c2 < bump and rebound < c3 < bump
                and rebound < c4 < bump):  # a strut is on its bump or rebound stop
            stop = self.stop_force
            vf, vr = Zs_dot - a * theta_dot, Zs_dot + b * theta_dot
            f1 += stop(c1, Zu_dot_fl - vf - tf * phi_dot)
            f2 += stop(c2, Zu_dot_fr - vf + tf * phi_dot)
            f3 += stop(c3, Zu_dot_rl - vr - tr * phi_dot)
            f4 += stop(c4, Zu_dot_rr - vr + tr * phi_dot)
        # Tyre normal loads: linear spring and damper, zero at lift-off.
        r1, r2, r3, r4 = inp.road_z
        v1, v2, v3, v4 = inp.road_zdot
        fz1 = max(0.0, kt * (d1 + r1 - Zu_fl) + ct * (v1 - Zu_dot_fl))
        fz2 = max(0.0, kt * (d2 + r2 - Zu_fr) + ct * (v2 - Zu_dot_fr))
        fz3 = max(0.0, kt * (d3 + r3 - Zu_rl) + ct * (v3 - Zu_dot_rl))
        fz4 = max(0.0, kt * (d4 + r4 - Zu_rr) + ct * (v4 - Zu_dot_rr))
        # Tyre forces from the wheel frames to the vehicle frame.
        df = inp.steering_wheel_angle * inv_ratio
        dr = c_dphi * phi
        cf, sf, cr, sr = math.cos(df), math.sin(df), math.cos(dr), math.sin(dr)
        x1, x2, x3, x4 = inp.Fx
        y1, y2, y3, y4 = inp.Fy
        fy_f = (x1 + x2) * sf + (y1 + y2) * cf
        fy_r = (x3 + x4) * sr + (y3 + y4) * cr
        fx_lr = (x1 - x2) * cf - (y1 - y2) * sf, (x3 - x4) * cr - (y3 - y4) * sr
        # Unsprung masses: tyre, suspension and geometric (roll-centre) load transfer.
        gf = geo_f * fy_f
        gr = geo_r * fy_r
        w1d = (fz1 - f1 + gf) * inv_mu - g
        w2d = (fz2 - f2 - gf) * inv_mu - g
        w3d = (fz3 - f3 + gr) * inv_mu - g
        w4d = (fz4 - f4 - gr) * inv_mu - g
        zsdd = (f1 + f2 + f3 + f4) * inv_ms - g
        # Lateral, roll and yaw:  A [vdot, phidd, rdot] = (b1, b2, b3),  A21 = A12, A31 = A13.
        rr = r * r
        b1 = fy_f + fy_r - mass * u0 * r - ms_hs * rr * phi
        b2 = (tf * (f1 - f2) + tr * (f3 - f4) + ms_hs * (g * phi + u0 * r)
              + c_roll_rr * rr * phi - c_roll_thr * theta_dot * r)
        mz = a * fy_f - b * fy_r - tf * fx_lr[0] - tr * fx_lr[1]
        if mz_in_yaw:
            mz += sum(inp.Mz)
        b3 = mz - mu_ab * u0 * r - 2.0 * ixz * theta_dot * r + ms_hs * phi * r * v
        a11, a12, a13, a22, a32 = mass, -ms_hs, mu_ab, ix_ra, -ixz
        a23 = -ixz + c_izx * theta
        a33 = iz_tot + 2.0 * ixz * theta
        k11 = a22 * a33 - a23 * a32  # cofactors
        k12 = a23 * a13 - a12 * a33
        k13 = a12 * a32 - a22 * a13
        inv_det = 1.0 / (a11 * k11 + a12 * k12 + a13 * k13)
        vd = (k11 * b1 + (a13 * a32 - a12 * a33) * b2 + (a12 * a23 - a13 * a22) * b3) * inv_det
        pd = (k12 * b1 + (a11 * a33 - a13 * a13) * b2 + (a13 * a12 - a11 * a23) * b3) * inv_det
        rd = (k13 * b1 + (a12 * a13 - a11 * a32) * b2 + (a11 * a22 - a12 * a12) * b3) * inv_det
        qd = (b * (f3 + f4) - a * (f1 + f2) - c_pitch_phr * phi_dot * r - c_iyz * phi * rd
              + ixz * rr - c_izx * rr * theta) * inv_iyy
        cpsi, spsi = math.cos(psi), math.sin(psi)
        return [u0 * cpsi - v * spsi, u0 * spsi + v * cpsi, Zs_dot, Zu_dot_fl, Zu_dot_fr,
                Zu_dot_rl, Zu_dot_rr, phi_dot, theta_dot, r, vd, zsdd, w1d, w2d, w3d, w4d, pd, qd,
                rd]

    def stop_force(self, c: float, c_dot: float) -> float:
        """Force of the bump or rebound stop [N] (positive pushes body and wheel apart) at strut
        compression ``c`` [m] and rate ``c_dot`` [m/s]: zero within the clearances, beyond them
        ``k d (1 + (d/d_p)^2) max(0, 1 + alpha d_dot)`` for the stop's deflection ``d``
        (elastomer stiffening with Hunt-Crossley damping: no jump at contact, never pulls)."""
        bump, rebound, k, inv_dp2, alpha = self._stop
        if c > bump:
            d = c - bump
            return k * d * (1.0 + d * d * inv_dp2) * max(0.0, 1.0 + alpha * c_dot)
        if c < rebound:
            d = rebound - c
            return -k * d * (1.0 + d * d * inv_dp2) * max(0.0, 1.0 - alpha * c_dot)
        return 0.0

    def stop_substeps(self, x, xd, h: float) -> int:
        """Equal parts to split an RK4 step ``h`` from state ``x`` (derivative ``xd``) into: 1
        unless a strut is on a stop or reaches one within ``h`` (at its present rate and
        acceleration); then enough parts that the wheel on the stop's tangent rate and damping
        at the deflection it would reach has ``omega h <= 0.3`` and ``(damping / Mu) h <= 0.3``
        (at most MAX_STOP_SUBSTEPS)."""
        bump, rebound, k, inv_dp2, alpha = self._stop
        if k == 0.0:
            return 1
        disp, vel = self.strut_motion(x)
        acc = self.strut_motion(xd)[1]
        hh = 0.5 * h * h
        rate = 0.0  # the largest of omega and damping / Mu [1/s]
        for c, v, a in zip(disp, vel, acc):
            reach = c + h * v + hh * a
            if rebound < reach < bump and rebound < c < bump:
                continue
            d = max(reach - bump, rebound - reach, c - bump, rebound - c)
            if d > 0.0:
                tangent = k * (1.0 + 3.0 * d * d * inv_dp2) * (1.0 + alpha * abs(v))
                damping = alpha * k * d * (1.0 + d * d * inv_dp2)
                rate = max(rate, math.sqrt(tangent * self._inv_mu), damping * self._inv_mu)
        return min(MAX_STOP_SUBSTEPS, max(1, math.ceil(rate * h / 0.3)))

    def steer_angles(self, x, steering_wheel_angle: float) -> tuple[float, float, float, float]:
        """Road-wheel steer angles [rad] at state ``x`` for the handwheel angle
        ``steering_wheel_angle`` [rad], positive to the left: handwheel / ratio at the front,
        roll steer c_dphi * phi at the rear (follows the roll, i.e. understeers)."""
        df = steering_wheel_angle / self.params.steering_ratio
        dr = self.params.roll_steer_coefficient * x[STATE_INDEX["phi"]]
        return (df, df, dr, dr)

    def tyre_kinematics(self, x, inp: VehicleInputs) -> TyreKinematics:
        """Slip angle, slip ratio, inclination, contact speed and load of each tyre at state
        ``x`` with inputs ``inp``: the contact-point velocity (u0 - y r, v + x r) rotated into
        the wheel frame."""
        p, s = self.params, State._make(x)
        a, b, tf, tr = p.a, p.b, p.tf, p.tr
        u0, v, r = p.forward_speed, s.v, s.r
        df, _, dr, _ = self.steer_angles(x, inp.steering_wheel_angle)
        cf, sf, cr, sr = math.cos(df), math.sin(df), math.cos(dr), math.sin(dr)
        uy_f, uy_r = v + a * r, v - b * r
        ux_fl, ux_fr = u0 - tf * r, u0 + tf * r
        ux_rl, ux_rr = u0 - tr * r, u0 + tr * r
        vx = (ux_fl * cf + uy_f * sf, ux_fr * cf + uy_f * sf,
              ux_rl * cr + uy_r * sr, ux_rr * cr + uy_r * sr)
        vy = (uy_f * cf - ux_fl * sf, uy_f * cf - ux_fr * sf,
              uy_r * cr - ux_rl * sr, uy_r * cr - ux_rr * sr)
        alpha = (math.atan(vy[0] / abs(vx[0])), math.atan(vy[1] / abs(vx[1])),
                 math.atan(vy[2] / abs(vx[2])), math.atan(vy[3] / abs(vx[3])))
        kt, ct = p.tyre_stiffness, p.tyre_damping
        fz = tuple([max(0.0, kt * (d + zr - z) + ct * (zrd - w)) for d, zr, z, zrd, w in zip(
            self.preloads.tyre_deflection, inp.road_z, (s.Zu_fl, s.Zu_fr, s.Zu_rl, s.Zu_rr),
            inp.road_zdot, (s.Zu_dot_fl, s.Zu_dot_fr, s.Zu_dot_rl, s.Zu_dot_rr))])
        gamma = p.camber_coefficient * s.phi
        return TyreKinematics(alpha, (0.0,) * 4, (gamma,) * 4, vx, fz)

    def strut_motion(self, x) -> tuple[tuple, tuple]:
        """Strut compression [m] and its rate [m/s] of the state ``x`` (positive when wheel and
        body approach), relative to the static state (of a state derivative: their rate and
        acceleration)."""
        (_, _, Zs, Zu_fl, Zu_fr, Zu_rl, Zu_rr, phi, theta, _, _, Zs_dot, Zu_dot_fl, Zu_dot_fr,
         Zu_dot_rl, Zu_dot_rr, phi_dot, theta_dot, _) = x
        p = self.params
        a, b, tf, tr = p.a, p.b, p.tf, p.tr
        zf, zr = Zs - a * theta, Zs + b * theta
        vf, vr = Zs_dot - a * theta_dot, Zs_dot + b * theta_dot
        rf, rr, rfd, rrd = tf * phi, tr * phi, tf * phi_dot, tr * phi_dot
        return ((Zu_fl - zf - rf, Zu_fr - zf + rf, Zu_rl - zr - rr, Zu_rr - zr + rr),
                (Zu_dot_fl - vf - rfd, Zu_dot_fr - vf + rfd, Zu_dot_rl - vr - rrd,
                 Zu_dot_rr - vr + rrd))

    def output_values(self, x, inp: VehicleInputs, start=None) -> tuple[float, ...]:
        """All outputs in :data:`OUTPUT_NAMES` order; accelerations are evaluated at (x, inp),
        the step-mean ones over the step from ``start`` = (state, step length [s]) to ``x``
        (None: no step yet, the instantaneous ones)."""
        body = self.dynamic_outputs(x, inp)
        means = (means_before_a_step(body) if start is None
                 else step_mean_accelerations(start[0], x, start[1]))
        return body + self.kinematic_outputs(x, inp) + self.position_outputs(x) + means

    def dynamic_outputs(self, x, inp: VehicleInputs) -> tuple[float, ...]:
        """The :data:`BODY_OUTPUTS` (body motion and accelerations, a_y, RCF) at (``x``,
        ``inp``): the outputs that depend on the force inputs. The lateral acceleration a_y is
        the sprung-mass CG's, as the paper defines it and uses it in the RCF (its Eq. 20);
        ``lateral_accel_roll_axis`` is that of the roll-axis point O below the CG (docs/model.md,
        sections 2 and 8)."""
        p = self.params
        s, d = State._make(x), State._make(self.derivatives(x, inp))   # d: the rates of s
        ay_axis = d.v + p.forward_speed * s.r
        ay = ay_axis - p.hs * d.phi_dot + p.hs * s.r * s.r * s.phi   # A_G,y of docs/model.md
        rcf = (p.gravity * (0.5 * (p.tf + p.tr) - p.hs * abs(s.phi))
               - abs(ay) * (p.hs + p.hra + s.Zs) - p.Ixx * abs(d.phi_dot) / p.sprung_mass)
        return (s.phi, s.phi_dot, d.phi_dot, s.theta, s.theta_dot, d.theta_dot, s.Zs, d.Zs_dot,
                s.r, ay, ay_axis, s.v, rcf)

    def position_outputs(self, x) -> tuple[float, float, float]:
        """The :data:`POSITION_OUTPUTS` of the state ``x``: yaw angle [rad] and the earth-fixed
        position of the sprung-mass CG [m], which the roll puts ``hs phi`` to the right of the
        reference point O (rho_G = (0, -hs phi), docs/model.md section 2)."""
        s = State._make(x)
        shift = self.params.hs * s.phi
        return (s.psi, s.X + shift * math.sin(s.psi), s.Y - shift * math.cos(s.psi))

    def kinematic_outputs(self, x, inp: VehicleInputs) -> tuple[float, ...]:
        """The :data:`KINEMATIC_OUTPUT_NAMES` at (``x``, ``inp``): strut motion and tyre
        kinematics per wheel."""
        tk = self.tyre_kinematics(x, inp)
        disp, vel = self.strut_motion(x)
        bump, rebound, _, _, _ = self._stop
        if max(disp) < bump and min(disp) > rebound:
            stop = (0.0,) * 4
        else:
            stop = tuple(map(self.stop_force, disp, vel))
        return disp + vel + stop + tk.Fz + tk.alpha + tk.kappa + tk.gamma + tk.Vx

    def outputs(self, x, inp: VehicleInputs, start=None) -> dict[str, float]:
        """All outputs by name (see :data:`OUTPUT_NAMES`; ``start`` as for
        :meth:`output_values`)."""
        return dict(zip(OUTPUT_NAMES, self.output_values(x, inp, start)))


def means_before_a_step(body) -> tuple[float, ...]:
    """The :data:`STEP_MEAN_OUTPUTS` before any step: the instantaneous accelerations among
    ``body``, the :data:`BODY_OUTPUTS` values."""
    return tuple(body[i] for i in _MEAN_OF)


def step_mean_accelerations(x_start, x_end, dt: float) -> tuple[float, ...]:
    """The :data:`STEP_MEAN_OUTPUTS` of a step of ``dt`` [s] from the state ``x_start`` to
    ``x_end``: each rate's change over the step divided by ``dt``."""
    return tuple((x_end[i] - x_start[i]) / dt for i in _MEAN_RATES)


def rk4_step(model: Vehicle9DOF, x, inp: VehicleInputs, dt: float, substeps: int = 1) -> list:
    """Advance ``x`` by ``dt`` with classical RK4 in ``substeps`` equal steps, inputs held; a
    substep that reaches a bump or rebound stop is split as :meth:`Vehicle9DOF.stop_substeps`
    asks (the stops are far stiffer than the springs). Returns the new state."""
    f = model.derivatives
    h = dt / substeps
    for _ in range(substeps):
        xd = f(x, inp)
        n = model.stop_substeps(x, xd, h)
        x = _rk4(f, x, xd, inp, h / n, n)
    return x


def _rk4(f, x, xd, inp: VehicleInputs, h: float, n: int) -> list:
    """``n`` classical RK4 steps of size ``h`` of ``dx/dt = f(x, inp)``; ``xd = f(x, inp)``."""
    hh, h6 = 0.5 * h, h / 6.0
    k1 = xd
    for i in range(n):
        if i:
            k1 = f(x, inp)
        k2 = f([xi + hh * ki for xi, ki in zip(x, k1)], inp)
        k3 = f([xi + hh * ki for xi, ki in zip(x, k2)], inp)
        k4 = f([xi + h * ki for xi, ki in zip(x, k3)], inp)
        x = [xi + h6 * (p1 + 2.0 * (p2 + p3) + p4) for xi, p1, p2, p3, p4 in zip(x, k1, k2, k3, k4)]
    return x
