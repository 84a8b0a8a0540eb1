"""The vehicle9dof FMU: builds, validates, simulates alone, matches the physics module."""
import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from cosim.build import build_fmu
from cosim.master import SimulationError, simulate
from cosim.settings import MasterSettings
from cosim.system import Component, System
from fmus.vehicle9dof.model import (
    OUTPUT_NAMES,
    STEP_MEAN_NAMES,
    Vehicle9DOF,
    VehicleInputs,
    VehicleParams,
    initial_state,
    rk4_step,
    static_preloads,
)
from fmus.vehicle9dof.vehicle9dof import vehicle9dof


@pytest.fixture(scope="module")
def fmu_path(fmu_dir):
    return str(build_fmu("vehicle9dof", build_dir=fmu_dir))


def signals(times, **columns):
    """Input table for simulate_fmu."""
    table = np.zeros(len(times), dtype=[("time", float)] + [(n, float) for n in columns])
    table["time"] = times
    for name, values in columns.items():
        table[name] = values
    return table


def test_fmu_validates(fmu_path):
    assert validate_fmu(fmu_path) == []
    names = {v.name for v in read_model_description(fmu_path).modelVariables}
    assert set(OUTPUT_NAMES) <= names
    for q in ("road_z", "strut_force", "Fx", "Fy", "Mz"):
        assert {f"{q}_{w}" for w in ("fl", "fr", "rl", "rr")} <= names


def test_fmu_alone_stays_static_and_matches_module(fmu_path):
    result = simulate_fmu(fmu_path, stop_time=0.5, output_interval=1e-3,
                          output=list(OUTPUT_NAMES))
    params = VehicleParams()
    expected = Vehicle9DOF(params, static_preloads(params)).outputs(initial_state(),
                                                                   VehicleInputs())
    assert result["time"][-1] == pytest.approx(0.5)
    expected["x_global"] = params.forward_speed * result["time"]    # it drives straight on
    for name in OUTPUT_NAMES:
        assert np.allclose(result[name], expected[name], rtol=1e-12, atol=1e-12), name
    assert expected["Fz_fl"] > expected["Fz_rl"] > 3000.0  # CG nearer the front axle


@pytest.mark.parametrize("mz_in_yaw", [True, False])
def test_fmu_reproduces_module_integration(fmu_path, mz_in_yaw):
    """Prescribed tyre forces and moments, a road ramp and parameter changes (the Boolean
    aligning_moment_in_yaw among them), 2 ms steps with 1 ms RK4 substeps: the FMU follows the
    module's held-input RK4 and backward-difference road rate."""
    step, n, ramp = 2e-3, 150, 0.05
    times = np.arange(n + 1) * step
    fy = np.where(times >= 0.1, 800.0, 0.0)
    mz = -0.05 * fy
    table = signals(times, road_z_fl=ramp * times, Fy_fl=fy, Fy_fr=fy, Fy_rl=fy, Fy_rr=fy,
                    Mz_fl=mz, Mz_fr=mz)
    result = simulate_fmu(fmu_path, stop_time=n * step, output_interval=step, input=table,
                          start_values={"max_substep": 1e-3, "arb_front": 40e3,
                                        "aligning_moment_in_yaw": mz_in_yaw},
                          output=list(OUTPUT_NAMES))

    def module(switch):
        """The module's outputs after each step, with aligning_moment_in_yaw = switch."""
        params = VehicleParams(arb_front=40e3, aligning_moment_in_yaw=switch)
        model = Vehicle9DOF(params, static_preloads(params))
        x, outputs = initial_state(), []
        for k, t in enumerate(times[:-1]):
            inp = VehicleInputs(road_z=(ramp * t, 0.0, 0.0, 0.0),
                                road_zdot=(ramp if k else 0.0, 0.0, 0.0, 0.0), Fy=(fy[k],) * 4,
                                Mz=(mz[k], mz[k], 0.0, 0.0))
            x, start = rk4_step(model, x, inp, step, 2), x
            outputs.append(model.outputs(x, inp, (start, step)))
        return outputs

    for k, out in enumerate(module(mz_in_yaw)):
        for name in ("roll", "roll_accel", "yaw_rate", "lateral_accel",
                     "lateral_accel_roll_axis", "bounce", "Fz_fl", "alpha_rr",
                     "strut_velocity_fl", "rcf", *STEP_MEAN_NAMES):
            assert result[name][k + 1] == pytest.approx(out[name], rel=1e-9, abs=1e-12), name
    assert result["roll"][-1] > 1e-3  # leftward tyre forces roll the body to the right
    # the FMU took the switch: the other setting's yaw rate is not the FMU's
    assert abs(module(not mz_in_yaw)[-1]["yaw_rate"] - result["yaw_rate"][-1]) > 1e-3


def test_bad_parameter_fails_initialisation(fmu_path):
    system = System([Component("vehicle", "vehicle9dof", {"sprung_mass": -1.0})], [])
    with pytest.raises(SimulationError, match="sprung_mass = -1.0 kg is outside"):
        simulate(system, {"vehicle9dof": fmu_path}, 0.01, MasterSettings(1e-3))


def test_nan_steering_is_an_error_before_the_run(fmu_path):
    system = System([Component("vehicle", "vehicle9dof",
                               {"steering_wheel_angle": float("nan")})], [])
    with pytest.raises(SimulationError, match=r"vehicle: setting parameters failed: .*input "
                                              r"steering_wheel_angle = nan is not finite"):
        simulate(system, {"vehicle9dof": fmu_path}, 0.01, MasterSettings(1e-3))


def test_nan_steering_during_the_run_stops_with_time_and_input():
    car = vehicle9dof(instance_name="car")
    car.setup_experiment(0.0, None, None)
    car.enter_initialization_mode()
    car.exit_initialization_mode()
    assert car.do_step(0.0, 1e-3)
    vr = next(v.value_reference for v in car.vars.values() if v.name == "steering_wheel_angle")
    car.set_real([vr], [float("nan")])
    assert not car.do_step(1e-3, 1e-3)
    message = car.log_queue[-1].msg
    assert "steering_wheel_angle" in message and "t=0.001" in message


def test_divergence_stops_with_time_and_variable():
    """Adapter class used directly: an absurd strut force makes the state leave its bounds
    (without the end stops, which would hold it)."""
    car = vehicle9dof(instance_name="car")
    car.setup_experiment(0.0, None, None)
    car.enter_initialization_mode()
    stiffness = next(v.value_reference for v in car.vars.values() if v.name == "stop_stiffness")
    car.set_real([stiffness], [0.0])
    car.exit_initialization_mode()
    vr = next(v.value_reference for v in car.vars.values() if v.name == "strut_force_fl")
    car.set_real([vr], [1e7])
    steps = [car.do_step(k * 1e-3, 1e-3) for k in range(20)]
    assert steps[0] and not steps[-1]
    message = car.log_queue[0].msg
    assert "state diverged at t=" in message and "Zu_fl" in message
