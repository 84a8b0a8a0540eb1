"""The manoeuvre signals, directly and through the built FMU."""
import math

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from fmus.manoeuvre.model import ManoeuvreParams, end_time, handwheel_angle, road


def test_fishhook_timing_and_levels():
    p = ManoeuvreParams()
    amp = math.radians(270.0)
    assert handwheel_angle(p, 0.999) == 0.0
    assert handwheel_angle(p, 1.375) == pytest.approx(amp)
    assert handwheel_angle(p, 1.5) == pytest.approx(amp)                      # dwell
    assert handwheel_angle(p, 1.625 + 0.375) == pytest.approx(0.0, abs=1e-12)  # zero crossing
    assert handwheel_angle(p, 3.0) == pytest.approx(-amp)                     # hold
    assert handwheel_angle(p, 5.375 + 0.1875) == pytest.approx(-amp / 2)
    assert end_time(p) == pytest.approx(5.75)
    t = np.linspace(0, 7, 7001)
    rate = np.diff([handwheel_angle(p, ti) for ti in t]) / np.diff(t)
    assert np.abs(rate).max() == pytest.approx(math.radians(720.0), rel=1e-6)


def test_bump_profile_and_rear_delay():
    p = ManoeuvreParams(scenario="bump", forward_speed=20 / 3.6)
    u = p.forward_speed
    t_mid_front = 1.0 + 0.5 / u
    z, _ = road(p, t_mid_front)
    assert z[0] == pytest.approx(0.08) and z[1] == 0.0 and z[3] == 0.0
    z, _ = road(p, t_mid_front + p.wheelbase / u)
    assert z[2] == pytest.approx(0.08) and z[0] == 0.0
    # the rate output is the time derivative of the height
    t = 1.0 + 0.3 / u
    dt = 1e-7
    zdot_fd = (road(p, t + dt)[0][0] - road(p, t - dt)[0][0]) / (2 * dt)
    assert road(p, t)[1][0] == pytest.approx(zdot_fd, rel=1e-6)


def test_bad_parameters_name_the_parameter():
    with pytest.raises(ValueError, match="bump_length"):
        ManoeuvreParams(bump_length=-1.0)
    with pytest.raises(ValueError, match="scenario"):
        ManoeuvreParams(scenario="slalom")


def test_fmu_valid_and_matches_module(built):
    path = str(built["manoeuvre"])
    assert validate_fmu(path) == []
    r = simulate_fmu(path, stop_time=7.0, step_size=1e-3, output_interval=1e-3)
    p = ManoeuvreParams()
    expected = [handwheel_angle(p, t) for t in r["time"]]
    np.testing.assert_allclose(r["steering_wheel_angle"], expected, atol=1e-12)
    rb = simulate_fmu(path, stop_time=3.0, step_size=1e-3, output_interval=1e-3,
                      start_values={"scenario": "bump", "forward_speed": 20 / 3.6,
                                    "bump_side": "right"})
    assert rb["road_z_fr"].max() == pytest.approx(0.08, abs=1e-4)
    assert rb["road_z_fl"].max() == 0.0
