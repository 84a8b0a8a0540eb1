"""The monolithic reference solver: its own physics, and the co-simulation measured against it."""
import math

import numpy as np
import pytest

from cosim.reference import SolverError, reference_run, reference_solution
from cosim.result import Result
from cosim.results import deviations
from cosim.run import run_scenario
from cosim.scenarios import (
    FISHHOOK_METRICS,
    Scenario,
    bump,
    fishhook,
    fishhook_closed_loop,
    step_steer,
)
from fmus.manoeuvre.model import ManoeuvreParams
from fmus.vehicle9dof.model import (
    N_STATES,
    STATE_INDEX,
    STATE_NAMES,
    VELOCITIES,
    Vehicle9DOF,
    VehicleInputs,
    VehicleParams,
    static_preloads,
    steady_roll_gradient,
)

WHEELS = ("fl", "fr", "rl", "rr")
MOTION = ("roll", "roll_rate", "roll_accel", "pitch", "pitch_rate", "pitch_accel", "bounce",
          "bounce_accel", "yaw_rate", "lateral_accel", "lateral_velocity",
          *(f"strut_displacement_{w}" for w in WHEELS), *(f"strut_velocity_{w}" for w in WHEELS))
SCENARIOS = {"fishhook": lambda: fishhook(stop_time=3.5), "bump": lambda: bump(stop_time=3.0)}


def straight(duration):
    return Scenario("straight", ManoeuvreParams(scenario="straight"), duration, FISHHOOK_METRICS)


@pytest.fixture(scope="module")
def pair(fmu_dir):
    """(scenario, co-simulation, reference) per (scenario name, suspension), computed once."""
    cache = {}

    def get(name, suspension):
        if (name, suspension) not in cache:
            scenario = SCENARIOS[name]()
            cosim, _ = run_scenario(scenario, suspension, build_dir=fmu_dir)
            solution = reference_solution(scenario, suspension)
            cache[name, suspension] = (scenario, cosim, solution.sample(cosim.time),
                                       solution.dense())
        return cache[name, suspension]
    return get


# the HIS bump's reference solve takes some 13 s (docs/reference.md): a slow test
CASES = [pytest.param(n, s, marks=[pytest.mark.slow] if (n, s) == ("bump", "his") else [])
         for n in SCENARIOS for s in ("conventional", "his")]


@pytest.mark.parametrize("name, suspension", CASES)
def test_summary_metrics_within_1_5_percent_of_reference(pair, name, suspension):
    """With error control at its default tolerance, against the reference's true peaks (its
    dense output; measured at most 1.07 %: the HIS fishhook's min RCF)."""
    scenario, cosim, ref, dense = pair(name, suspension)
    metrics = {m.name: m for m in scenario.metrics}
    checked = ["peak_roll_angle"] + (["peak_lateral_accel", "min_rcf"] if name == "fishhook"
                                     else [])
    result = deviations(cosim, ref, [metrics[k] for k in checked], dense)
    assert result["peak_roll_angle"]["reference"] > math.radians(1.0)     # something happened
    for key in checked:
        assert result[key]["metric_rel"] < 0.015, (key, result[key])


@pytest.mark.parametrize("name, suspension", CASES)
def test_roll_history_within_0_3_percent_of_peak(pair, name, suspension):
    """The error control's roll history, at every accepted step, against the reference at
    the same times (measured 0.07-0.25 %: docs/cosimulation.md)."""
    scenario, cosim, ref, dense = pair(name, suspension)
    assert cosim.stepping["mode"] == "error-controlled"
    np.testing.assert_array_equal(ref.time, cosim.time)
    deviation = deviations(cosim, ref, scenario.metrics, dense)["peak_roll_angle"]
    assert deviation["column"] == "vehicle.roll"
    assert deviation["max_rel"] < 0.003, deviation


def test_reference_step_means_are_the_rate_changes_between_samples(pair):
    """The reference's step-mean accelerations are taken over the intervals between its
    samples, as the co-simulation's over its steps: each is its rate's change over the
    interval; at the first sample (no interval) the instantaneous acceleration; and close to
    the instantaneous one where the steps are short (the error control's, at the HIS
    fishhook's smooth roll)."""
    _, cosim, ref, _ = pair("fishhook", "his")
    dt = np.diff(ref.time)
    for rate, accel in (("roll_rate", "roll_accel"), ("pitch_rate", "pitch_accel")):
        mean = ref[f"vehicle.{accel}_mean"]
        np.testing.assert_allclose(mean[1:], np.diff(ref[f"vehicle.{rate}"]) / dt,
                                   rtol=1e-9, atol=1e-12)
        assert mean[0] == ref[f"vehicle.{accel}"][0]
    roll, mean = ref["vehicle.roll_accel"], ref["vehicle.roll_accel_mean"]
    assert np.abs(mean - roll).max() < 0.05 * np.abs(roll).max()
    # the co-simulation's are its own rate changes over its steps, too
    np.testing.assert_allclose(cosim["vehicle.roll_accel_mean"][1:],
                               np.diff(cosim["vehicle.roll_rate"]) / dt, rtol=1e-9, atol=1e-12)


def test_velocity_states_are_the_models_rates():
    """The states the reference gives the rate tolerance and the modal analysis the kinetic
    energy of are the vehicle model's velocities: each position's derivative is one of them
    (at zero yaw angle the lateral position's too); the longitudinal position X moves at the
    constant forward speed, which is no state."""
    p = VehicleParams()
    car = Vehicle9DOF(p, static_preloads(p))
    x = np.random.default_rng(1).normal(scale=1e-2, size=N_STATES)
    x[STATE_INDEX["psi"]] = 0.0
    xd = car.derivatives(x.tolist(), VehicleInputs())
    positions = [name for name in STATE_NAMES if name not in VELOCITIES and name != "X"]
    assert len(positions) == len(VELOCITIES)
    assert xd[STATE_INDEX["X"]] == p.forward_speed
    for position, velocity in zip(positions, VELOCITIES):
        derivative, rate = xd[STATE_INDEX[position]], x[STATE_INDEX[velocity]]
        assert derivative == pytest.approx(rate, rel=1e-12), position


def test_reference_columns_are_the_cosimulation_columns(pair):
    for suspension in ("conventional", "his"):
        _, cosim, ref, dense = pair("fishhook", suspension)
        assert ref.columns == cosim.columns == dense.columns


@pytest.mark.parametrize("suspension", ["conventional", "his"])
def test_reference_holds_static_equilibrium_for_10_s(suspension):
    ref = reference_run(straight(10.0), suspension, sample_step=0.01)
    assert ref.time[-1] == pytest.approx(10.0)
    for name in MOTION:
        assert np.abs(ref[f"vehicle.{name}"]).max() < 1e-9, name
    p = VehicleParams()
    total = sum(ref[f"vehicle.Fz_{w}"] for w in WHEELS)
    np.testing.assert_allclose(total, p.total_mass * p.gravity, rtol=1e-12)
    if suspension == "his":
        np.testing.assert_allclose(ref["suspension.p_top_fl"], 1.5e6, rtol=1e-9)
        np.testing.assert_allclose(ref["suspension.strut_force_rr"],
                                   1.5e6 * math.pi / 4 * 0.0095 ** 2, rtol=1e-6)


def test_reference_steady_roll_gradient_matches_analytic():
    scenario = step_steer(handwheel_amplitude=math.radians(10.0), stop_time=6.0)
    ref = reference_run(scenario, "conventional", sample_step=0.01)
    assert np.abs(ref["vehicle.roll_rate"][-50:]).max() < 1e-6     # steady
    ay = ref["vehicle.lateral_accel"][-1]
    assert 0.3 < ay < 2.0
    gradient = ref["vehicle.roll"][-1] / ay
    assert gradient == pytest.approx(steady_roll_gradient(VehicleParams()), rel=0.02)


def test_closed_loop_fishhook_countersteers_when_roll_rate_falls_below_threshold():
    scenario = fishhook_closed_loop(stop_time=2.0)
    m = scenario.manoeuvre
    ref = reference_run(scenario, "his")
    t, swa, rate = ref.time, ref["manoeuvre.steering_wheel_angle"], ref["vehicle.roll_rate"]
    peak = m.start_time + m.handwheel_amplitude / m.steering_rate
    ramp = (t > peak + 0.005) & (swa < m.handwheel_amplitude - 1e-9) & (swa > 0.0)
    # during the counter-steer ramp swa = A - rate*(t - t_decision): recover t_decision
    decision = t[ramp] - (m.handwheel_amplitude - swa[ramp]) / m.steering_rate
    np.testing.assert_allclose(decision, decision[0], atol=1e-9)
    assert peak + 0.01 < decision[0] < peak + m.dwell - 0.01     # decided by the roll rate
    assert np.interp(decision[0], t, rate) == pytest.approx(m.roll_rate_threshold, rel=2e-3)
    assert rate[(t >= peak) & (t < decision[0] - 1e-3)].min() > m.roll_rate_threshold


def test_deviations_of_histories_and_metrics():
    t = np.arange(5) * 1e-3
    ref = Result(t, ["vehicle.roll"], np.array([[0.0], [1.0], [2.0], [-4.0], [1.0]]))
    other = Result(t, ["vehicle.roll"], np.array([[0.0], [1.5], [2.0], [-3.0], [1.0]]))
    out = deviations(other, ref, FISHHOOK_METRICS[:1])["peak_roll_angle"]
    assert (out["max_abs"], out["max_rel"]) == (1.0, 0.25)       # |1.5 - 1|, |-3 + 4| of 4
    assert (out["cosim"], out["reference"]) == (3.0, 4.0)
    assert out["metric_abs"] == 1.0 and out["metric_rel"] == 0.25


def test_deviation_from_a_zero_reference_is_absolute_only():
    """A reference that stays at zero has no relative deviation: None (null in the summary
    JSON), never inf or nan; the absolute deviation is still there."""
    t = np.arange(3) * 1e-3
    ref = Result(t, ["vehicle.roll"], np.zeros((3, 1)))
    other = Result(t, ["vehicle.roll"], np.array([[0.0], [-0.5], [0.25]]))
    out = deviations(other, ref, FISHHOOK_METRICS[:1])["peak_roll_angle"]
    assert out["max_abs"] == 0.5 and out["metric_abs"] == 0.5
    assert out["max_rel"] is None and out["metric_rel"] is None


def test_deviation_needs_the_same_sample_times():
    t = np.arange(5) * 1e-3
    ref = Result(t, ["vehicle.roll"], np.ones((5, 1)))
    with pytest.raises(ValueError, match=r"\(4 samples\) and the reference \(5 samples\) are "
                                         "not sampled at the same times"):
        deviations(Result(t[:4], ref.columns, ref.data[:4]), ref, FISHHOOK_METRICS[:1])
    with pytest.raises(ValueError, match="not sampled at the same times"):
        deviations(Result(t + 0.5, ref.columns, ref.data), ref, FISHHOOK_METRICS[:1])


def test_bad_input_is_one_clear_error():
    with pytest.raises(ValueError, match="suspension = 'air' is not one of"):
        reference_run(straight(0.1), "air")
    with pytest.raises(ValueError, match="sample_step = 0"):
        reference_run(straight(0.1), "conventional", sample_step=0)
    with pytest.raises(ValueError, match="vehicle parameter 'mass' is unknown"):
        reference_run(straight(0.1), "conventional", vehicle={"mass": 1.0})
    with pytest.raises(ValueError, match="sprung_mass = -1.0 kg is outside the allowed range"):
        reference_run(straight(0.1), "conventional", vehicle={"sprung_mass": -1.0})
    with pytest.raises(ValueError, match="R_VC = 0.0"):
        reference_run(straight(0.1), "his", suspension_parameters={"R_VC": 0.0})
    with pytest.raises(ValueError, match="no_such.tir: tyre property file not found"):
        reference_run(straight(0.1), "his", tyre={"tir_file": "no_such.tir"})


def test_diverging_solve_names_the_time():
    # springs and bars too soft for the CG height: roll is unstable and capsizes in a turn
    # (without end stops, which would hold it)
    soft = {"spring_stiffness": 100.0, "arb_front": 0.0, "arb_rear": 0.0, "stop_stiffness": 0.0}
    with pytest.raises(SolverError, match=r"diverged at t = \d+\.\d+ s: roll = "):
        reference_run(step_steer(handwheel_amplitude=math.radians(20.0), stop_time=8.0),
                      "conventional", vehicle=soft)


def test_strut_at_its_end_stop_stops_the_his_solve_with_the_time():
    """Without the vehicle's bump stops (which keep this strut below 71 mm) the 0.3 m bump
    drives the HIS piston to the end of its stroke."""
    with pytest.raises(SolverError, match=r"diverged at t = 1\.0\d+ s: strut fl compression "
                                          r"0.075 m reached its end stop"):
        reference_run(bump(bump_height=0.3, stop_time=1.5), "his",
                      vehicle={"stop_stiffness": 0.0})
