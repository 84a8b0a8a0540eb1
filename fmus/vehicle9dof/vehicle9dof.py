"""FMI 2.0 co-simulation adapter for the nine-DOF vehicle (physics in model.py).

Inputs are held over a communication step; the 19 states are integrated with classical RK4 in
substeps of at most ``max_substep``. The road velocity for the tyre damper is the backward
difference of the ``road_z_<w>`` samples. Outputs that depend directly on inputs (tyre loads,
slip angles, accelerations) are computed lazily on the first read after a step or an input
change; the step-mean accelerations (model.STEP_MEAN_OUTPUTS) are set by the step.
"""
import math
from dataclasses import dataclass

from pythonfmu.default_experiment import DefaultExperiment

from fmus.declarations import param, validate
from fmus.fmi_base import ModelError, PhysicsSlave
from fmus.vehicle9dof.model import (
    BODY_OUTPUTS,
    KINEMATIC_OUTPUT_NAMES,
    POSITION_OUTPUTS,
    STATE_LIMITS,
    STATE_NAMES,
    STEP_MEAN_NAMES,
    STEP_MEAN_OUTPUTS,
    WHEELS,
    Vehicle9DOF,
    VehicleInputs,
    VehicleParams,
    initial_state,
    means_before_a_step,
    rk4_step,
    static_preloads,
    step_mean_accelerations,
)


@dataclass(frozen=True)
class Integration:
    """The FMU's own integration setting (not a physical parameter: the reference ignores it).
    Checked when made (a one-line ValueError)."""

    max_substep: float = param(2e-3, "s", "Largest RK4 step inside one communication step",
                               low=0.0, high=1.0, low_open=True)

    def __post_init__(self):
        validate(self)


_BODY_OUTPUTS = (  # name, unit, description (same order as model.BODY_OUTPUTS)
    ("roll", "rad", "Roll angle (positive = right side down)"),
    ("roll_rate", "rad/s", "Roll rate"),
    ("roll_accel", "rad/s2", "Roll acceleration"),
    ("pitch", "rad", "Pitch angle (positive = nose down)"),
    ("pitch_rate", "rad/s", "Pitch rate"),
    ("pitch_accel", "rad/s2", "Pitch acceleration"),
    ("bounce", "m", "Vertical displacement Z_s of the sprung-mass CG (up)"),
    ("bounce_accel", "m/s2", "Vertical acceleration of the sprung-mass CG"),
    ("yaw_rate", "rad/s", "Yaw rate (positive = turning left)"),
    ("lateral_accel", "m/s2", "Lateral acceleration a_y of the sprung-mass CG "
     "(dv/dt + u0 r - hs roll_accel + hs r^2 roll), the paper's a_y"),
    ("lateral_accel_roll_axis", "m/s2", "Lateral acceleration dv/dt + u0 r of the roll-axis "
     "point below the sprung-mass CG"),
    ("lateral_velocity", "m/s", "Lateral velocity v in the vehicle frame"),
    ("rcf", "m2/s2", "Rollover Critical Factor, paper Eq. (20) with z up, from a_y at the "
     "CG"),
)

_WHEEL_OUTPUTS = (  # quantity, unit, description (same order as model.WHEEL_OUTPUTS)
    ("strut_displacement", "m", "Strut compression (positive when wheel and body approach)"),
    ("strut_velocity", "m/s", "Strut compression velocity"),
    ("stop_force", "N", "Bump (> 0) or rebound (< 0) stop force, positive pushing apart"),
    ("Fz", "N", "Tyre normal load"),
    ("alpha", "rad", "Slip angle atan(Vcy/|Vcx|) (ISO/TNO)"),
    ("kappa", "1", "Longitudinal slip (always 0: no wheel spin DOF)"),
    ("gamma", "rad", "Inclination angle (positive = top leaning right)"),
    ("Vx", "m/s", "Longitudinal contact-point speed in the wheel frame"),
)

_POSITION_OUTPUTS = (  # name, unit, description (same order as model.POSITION_OUTPUTS)
    ("yaw_angle", "rad", "Yaw angle psi: heading from the earth-fixed X axis (ISO 8855, "
     "positive turning left)"),
    ("x_global", "m", "Earth-fixed X position of the sprung-mass CG (ISO 8855 earth axes: X "
     "along the heading at the start, origin at the CG's start position)"),
    ("y_global", "m", "Earth-fixed Y position of the sprung-mass CG (ISO 8855 earth axes: Y "
     "to the left of the heading at the start)"),
)

_INPUTS = (  # quantity, unit, description
    ("road_z", "m", "Road height under the tyre"),
    ("strut_force", "N", "External strut force (positive pushes body and wheel apart)"),
    ("Fx", "N", "Longitudinal tyre force in the wheel frame"),
    ("Fy", "N", "Lateral tyre force in the wheel frame"),
    ("Mz", "N.m", "Tyre aligning moment"),
)


class vehicle9dof(PhysicsSlave):
    """The FMU: handwheel, road, strut and tyre forces in; body motion, strut motion and tyre
    kinematics out (model.py), integrated over each step with the inputs held."""

    author = "HIS co-simulation toolkit"
    description = ("Nine-DOF full-car handling model: sprung body (bounce, roll about the roll "
                   "axis, pitch), lateral and yaw motion at constant speed, four unsprung masses")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=1e-3)
    # the 19 states, the step count that versions the kinematic cache, the last step's inputs
    # and road-rate history, whether the outputs are stale, and the last step's mean
    # accelerations
    state_attributes = ("x", "_steps", "_kinematic_key", "_held", "_road_prev", "_road_time",
                        "_stale", *STEP_MEAN_NAMES)

    def __init__(self, **kwargs):
        self._stale = False
        super().__init__(**kwargs)
        self.declare(VehicleParams)
        self.declare(Integration)
        self.real("steering_wheel_angle", "input", "rad", "Handwheel angle (positive = left)", 0.0)
        self._input_names = ["steering_wheel_angle"]
        for q, unit, desc in _INPUTS:
            for w in WHEELS:
                self.real(f"{q}_{w}", "input", unit, f"{desc} at {w}", 0.0)
                self._input_names.append(f"{q}_{w}")
        for name, unit, desc in _BODY_OUTPUTS:
            self.real(name, "output", unit, desc)
        for q, unit, desc in _WHEEL_OUTPUTS:
            for w in WHEELS:
                self.real(f"{q}_{w}", "output", unit, f"{desc} at {w}")
        for name, unit, desc in _POSITION_OUTPUTS:
            self.real(name, "output", unit, desc)
        body = {name: (unit, desc) for name, unit, desc in _BODY_OUTPUTS}
        for name, _, of in STEP_MEAN_OUTPUTS:
            unit, desc = body[of]
            self.real(name, "output", unit, f"{desc}: its mean over the last communication step "
                      f"(the rate's change over the step / the step; before the first step: "
                      f"{of}), for sampled records such as ride metrics")

    # -- helpers ---------------------------------------------------------------------------------
    def _read_inputs(self):
        """Current input values in _input_names order (finite: fmi_base refuses others)."""
        d = self.__dict__
        return [d[n] for n in self._input_names]

    def _inputs(self, values, road_zdot) -> VehicleInputs:
        return VehicleInputs(values[0], tuple(values[1:5]), road_zdot, tuple(values[5:9]),
                             tuple(values[9:13]), tuple(values[13:17]), tuple(values[17:21]))

    def _road_rate(self, road_z) -> tuple:
        """Backward difference of the road height since the previous step's sample."""
        elapsed = self.time - self._road_time
        if elapsed <= 0.0:
            return (0.0,) * 4
        return tuple((z - z0) / elapsed for z, z0 in zip(road_z, self._road_prev))

    def _refresh(self):
        """Outputs for the current state and inputs; the kinematic ones (and the position)
        only when the state, the steering or the road changed since they were last computed
        (a host that sets the tyre forces and reads again gets new accelerations for the price
        of one derivative)."""
        values = self._read_inputs()
        if self._held is not None and values == self._held[0]:
            inp = self._held[1]          # inputs not set since the step: the step's, held
        else:
            inp = self._inputs(values, self._road_rate(values[1:5]))
        key = (self._steps, *values[:5])
        if key != self._kinematic_key:
            self.__dict__.update(zip(KINEMATIC_OUTPUT_NAMES,
                                     self.model.kinematic_outputs(self.x, inp)))
            self.__dict__.update(zip(POSITION_OUTPUTS, self.model.position_outputs(self.x)))
            self._kinematic_key = key
        body = self.model.dynamic_outputs(self.x, inp)
        self.__dict__.update(zip(BODY_OUTPUTS, body))
        if self._steps == 0:             # no step yet: the step means are the instantaneous
            self.__dict__.update(zip(STEP_MEAN_NAMES, means_before_a_step(body)))
        self._stale = False

    # -- FMI life cycle --------------------------------------------------------------------------
    def setup(self):
        params = self.parameters(VehicleParams)
        self.parameters(Integration)
        values = self._read_inputs()
        preloads = static_preloads(params, values[5:9], values[1:5])
        self.model = Vehicle9DOF(params, preloads)
        self.x = initial_state()
        self._steps = 0                 # steps taken: the state's version for _refresh
        self._kinematic_key = None
        self._held = None               # (input values, inputs incl. road rate) of the last step
        self._road_prev = tuple(values[1:5])
        self._road_time = self.time
        self._refresh()

    def on_inputs(self):
        self._stale = True

    def get_real(self, vrs):
        if self._stale and self._failed is None:
            self._guard("output update", self._refresh)
        return super().get_real(vrs)

    def internal_steps(self, dt):
        return max(1, math.ceil(dt / self.max_substep - 1e-9))

    def step(self, t, dt):
        values = self._read_inputs()
        road_z = tuple(values[1:5])
        inp = self._inputs(values, self._road_rate(road_z))
        x = rk4_step(self.model, self.x, inp, dt, self.internal_steps(dt))
        self._check_state(x, t + dt)
        self.__dict__.update(zip(STEP_MEAN_NAMES, step_mean_accelerations(self.x, x, dt)))
        self.x = x
        self._steps += 1
        self._held = (values, inp)
        self._road_prev, self._road_time = road_z, t
        self._stale = True              # outputs are computed when read (inputs come first)

    def _check_state(self, x, t):
        if math.isfinite(sum(x)) and all(abs(x[i]) <= lim for i, _, lim in STATE_LIMITS):
            return
        for i, name in enumerate(STATE_NAMES):
            if not math.isfinite(x[i]):
                raise ModelError(f"state diverged at t={t:.6g} s: {name} = {x[i]!r}")
        i, name, lim = next(item for item in STATE_LIMITS if abs(x[item.index]) > item.limit)
        raise ModelError(f"state diverged at t={t:.6g} s: {name} = {x[i]:.6g} "
                         f"(limit +-{lim:g})")
