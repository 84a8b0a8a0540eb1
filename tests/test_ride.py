"""Ride metrics of the random_road scenario: on signals with known answers, on unevenly spaced
samples, and on co-simulated runs (symmetry, linearity); usable as sweep metrics."""
import math

import numpy as np
import pytest

from cosim.result import Result
from cosim.ride import metrics as ride
from cosim.ride.iso2631 import COMFORT_FACTORS, WE, WK
from cosim.run import run_scenario
from cosim.scenarios import SCENARIO_TYPES, random_road
from cosim.settings import FIXED_STEP, MasterSettings
from cosim.sweep.study import larger_is_better
from fmus.manoeuvre.model import WHEELS, last_start
from fmus.vehicle9dof.model import STEP_MEAN_OUTPUTS

FIXED = MasterSettings(step=FIXED_STEP)


def synthetic(scenario, signals: dict, dt: float = 2e-3, times=None) -> Result:
    """A run of ``scenario`` whose columns are the functions of time ``signals`` (the others
    the car at rest: 4000 N tyre loads, no strut travel)."""
    t = np.arange(0.0, scenario.stop_time + 0.5 * dt, dt) if times is None else times
    columns = {ride.BOUNCE: 0.0, ride.ROLL: 0.0, ride.PITCH: 0.0,
               **{f"vehicle.Fz_{w}": 4000.0 for w in WHEELS},
               **{f"vehicle.strut_displacement_{w}": 0.0 for w in WHEELS}}
    columns.update(signals)
    data = np.column_stack([np.broadcast_to(v(t) if callable(v) else v, t.shape)
                            for v in columns.values()])
    return Result(t, list(columns), data)


def sine(amplitude, f, offset=0.0):
    """A sine rising smoothly from rest over its first 0.5 s (the weighting has memory)."""
    return lambda t: offset + amplitude * np.sin(2 * math.pi * f * t) * np.clip(t / 0.5, 0, 1)


SCENARIO = random_road(road_length=200.0, forward_speed=20.0, start_time=4.0)  # weighting settled


def test_weighted_rms_of_sines_and_the_vibration_total_value():
    run = synthetic(SCENARIO, {ride.BOUNCE: sine(1.2, 5.0), ride.ROLL: sine(0.6, 1.0),
                               ride.PITCH: sine(0.4, 2.0)})
    bounce = 1.2 / math.sqrt(2) * WK.gain([5.0])[0]
    roll, pitch = 0.6 / math.sqrt(2) * WE.gain([1.0])[0], 0.4 / math.sqrt(2) * WE.gain([2.0])[0]
    assert ride.rms_bounce_accel_wk(run, SCENARIO) == pytest.approx(bounce, rel=2e-3)
    assert ride.rms_roll_accel_we(run, SCENARIO) == pytest.approx(roll, rel=2e-3)
    assert ride.rms_pitch_accel_we(run, SCENARIO) == pytest.approx(pitch, rel=2e-3)
    k = COMFORT_FACTORS
    total = math.sqrt(bounce ** 2 + (k["rx"] * roll) ** 2 + (k["ry"] * pitch) ** 2)
    assert ride.vibration_total(run, SCENARIO) == pytest.approx(total, rel=2e-3)
    stretch = SCENARIO.stop_time - last_start(SCENARIO.manoeuvre)[0]
    assert ride.vdv_bounce(run, SCENARIO) == pytest.approx(
        math.sqrt(2) * bounce * (3 / 8 * stretch) ** 0.25, rel=5e-3)
    assert ride.crest_factor_bounce(run, SCENARIO) == pytest.approx(math.sqrt(2), rel=5e-3)


def test_tyre_load_and_travel_metrics_count_the_stretch_only():
    begins = last_start(SCENARIO.manoeuvre)[0]
    before = lambda t: np.where((t > 0.5) & (t < begins - 0.1), 1.0, 0.0)   # noqa: E731
    run = synthetic(SCENARIO, {
        "vehicle.Fz_fl": lambda t: 4000.0 + 3000.0 * before(t) + 800.0 * np.sin(9.0 * t),
        "vehicle.Fz_rr": lambda t: 4000.0 + 400.0 * np.sin(7.0 * t),
        "vehicle.strut_displacement_rl": lambda t: 0.06 * before(t) + 0.026 * np.sin(11.0 * t),
        "vehicle.strut_displacement_fr": lambda t: 0.01 * np.sin(5.0 * t)})
    assert ride.dynamic_tyre_load(run, SCENARIO) == pytest.approx(800 / math.sqrt(2) / 4000,
                                                                   rel=5e-3)
    assert ride.rms_strut_travel(run, SCENARIO) == pytest.approx(0.026 / math.sqrt(2), rel=5e-3)
    assert ride.stroke_use(run, SCENARIO) == pytest.approx(0.026 / 0.065, rel=1e-3)


def test_stroke_use_is_measured_against_the_vehicles_own_stops():
    scenario = random_road(road_length=200.0, vehicle={"bump_stop_clearance": 0.04,
                                                      "rebound_stop_clearance": 0.08})
    run = synthetic(scenario, {"vehicle.strut_displacement_fl": sine(0.03, 2.0, offset=-0.01)})
    # compression peaks at 0.02 m of 0.04, extension at 0.04 m of 0.08: half of each
    assert ride.stroke_use(run, scenario) == pytest.approx(0.5, rel=2e-3)


def test_metrics_of_unevenly_spaced_samples_are_those_of_the_even_ones():
    rng = np.random.default_rng(3)
    uneven = np.concatenate(([0.0], np.cumsum(rng.uniform(0.5e-3, 3e-3, 20000))))
    uneven = uneven[uneven <= SCENARIO.stop_time]
    signals = {ride.BOUNCE: sine(1.0, 1.5), "vehicle.Fz_rl": lambda t: 4000 + 500 * np.sin(6 * t)}
    even, odd = synthetic(SCENARIO, signals), synthetic(SCENARIO, signals, times=uneven)
    for metric in (ride.rms_bounce_accel_wk, ride.vdv_bounce, ride.dynamic_tyre_load):
        assert metric(odd, SCENARIO) == pytest.approx(metric(even, SCENARIO), rel=1e-2)


def test_a_run_that_ends_before_the_stretch_has_no_ride_metric():
    cut = synthetic(SCENARIO, {}, times=np.arange(0.0, 4.0, 2e-3))   # a run cut short
    with pytest.raises(ValueError, match="the run ends before the rear wheels are on the full"):
        ride.rms_bounce_accel_wk(cut, SCENARIO)


@pytest.fixture(scope="module")
def runs(fmu_dir, built):
    """Each car on a 60 m class B road at 20 m/s, isotropic and in phase, and the
    conventional car on class A (fixed 2 ms steps)."""
    out = {}
    for car in ("his", "conventional"):
        for tracks in ("isotropic", "in_phase"):
            scenario = random_road(road_length=60.0, road_class="B", road_tracks=tracks)
            out[car, tracks] = scenario, run_scenario(scenario, car, FIXED,
                                                      build_dir=fmu_dir)[0]
    scenario = random_road(road_length=60.0, road_class="A")
    out["conventional", "class A"] = scenario, run_scenario(scenario, "conventional", FIXED,
                                                            build_dir=fmu_dir)[0]
    return out


@pytest.mark.parametrize("car", ["his", "conventional"])
def test_a_road_alike_under_both_tracks_does_not_roll_the_car(runs, car):
    rolled = ride.rms_roll_accel_we(*reversed(runs[car, "isotropic"]))
    level = ride.rms_roll_accel_we(*reversed(runs[car, "in_phase"]))
    assert rolled > 0.05                       # rad/s^2: the real road rolls it
    assert level < 1e-3 * rolled               # the car is symmetric left to right
    # and then the left and right tyres carry the same load changes
    scenario, run = runs[car, "in_phase"]
    assert np.abs(run["vehicle.Fz_fl"] - run["vehicle.Fz_fr"]).max() < 1e-3 * \
        np.abs(run["vehicle.Fz_fl"] - run["vehicle.Fz_fl"][0]).max()


def test_the_linear_car_responds_in_proportion_to_the_road(runs):
    # class B has 4x the Gd(n0) of class A: 2x the heights of the same seed, and the
    # conventional car (linear dampers and springs, stops not reached) 2x every response
    b, a = runs["conventional", "isotropic"], runs["conventional", "class A"]
    for metric in (ride.rms_bounce_accel_wk, ride.rms_roll_accel_we, ride.dynamic_tyre_load,
                   ride.rms_strut_travel):
        assert metric(b[1], b[0]) == pytest.approx(2.0 * metric(a[1], a[0]), rel=2e-3)
    assert ride.stroke_use(b[1], b[0]) < 0.5


def test_ride_metrics_are_sweep_metrics(built, tmp_path):
    from cosim import sweep

    path = tmp_path / "ride.toml"
    path.write_text('[study]\nsuspension = "his"\nscenarios = ["random_road"]\n'
                    'sampler = "lhs"\npoints = 2\nseed = 1\n'
                    'metrics = ["random_road.rms_bounce_accel_wk", "random_road.stroke_use"]\n'
                    '[parameters]\n"hydraulics.R_VC" = { low = 1.0e9, high = 2.0e10 }\n'
                    '[scenario.random_road]\nroad_class = "C"\nroad_length = 100.0\n')
    study = sweep.load_study(path, built)
    assert study.metrics == ("random_road.rms_bounce_accel_wk", "random_road.stroke_use")
    assert not larger_is_better("random_road.rms_bounce_accel_wk")   # smaller is better


@pytest.mark.slow
def test_his_ride_metrics_at_the_default_step_are_those_of_a_fine_step(fmu_dir, built):
    """The random road's default fixed step (2 ms) against 0.25 ms on the HIS car, class C
    at 72 km/h: the ride metrics, of the step-mean accelerations, agree within 1.5 % (measured
    on 12 s: 0.85 % at most, docs/ride.md). The instantaneous accelerations at the
    communication points would not: the strut force held over a step is the fluid network's
    at the step's end, and its body acceleration's Wk RMS is several per cent low at 2 ms."""
    scenario = random_road(road_length=100.0)
    default = SCENARIO_TYPES["random_road"].master_settings()
    assert default.step == FIXED_STEP
    coarse = run_scenario(scenario, "his", default, build_dir=fmu_dir)[0]
    fine = run_scenario(scenario, "his", MasterSettings(step=2.5e-4), build_dir=fmu_dir)[0]
    for metric in (ride.rms_bounce_accel_wk, ride.rms_roll_accel_we, ride.rms_pitch_accel_we,
                   ride.dynamic_tyre_load, ride.rms_strut_travel):
        assert metric(coarse, scenario) == pytest.approx(metric(fine, scenario), rel=0.015), \
            metric.__name__

    def instantaneous(run):
        """``run`` with the weighted columns replaced by the instantaneous accelerations."""
        data = run.data.copy()
        for mean, (name, _, of) in zip((ride.BOUNCE, ride.ROLL, ride.PITCH), STEP_MEAN_OUTPUTS):
            assert mean == f"vehicle.{name}"
            data[:, run.columns.index(mean)] = run[f"vehicle.{of}"]
        return Result(run.time, list(run.columns), data)

    wk = ride.rms_bounce_accel_wk(instantaneous(coarse), scenario)
    assert wk < 0.97 * ride.rms_bounce_accel_wk(instantaneous(fine), scenario)
