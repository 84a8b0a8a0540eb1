"""The paper's fishhook findings at the default settings (docs/results.md has the numbers)."""
import pytest

from cosim.results import metrics
from cosim.run import run_scenario
from cosim.scenarios import fishhook


@pytest.fixture(scope="module")
def fishhook_metrics(fmu_dir):
    scenario = fishhook()
    return {s: metrics(run_scenario(scenario, s, build_dir=fmu_dir)[0], scenario)
            for s in ("his", "conventional")}


def test_his_has_clearly_smaller_roll_angle_and_rate(fishhook_metrics):
    his, conv = fishhook_metrics["his"], fishhook_metrics["conventional"]
    assert his["peak_roll_angle"] < 0.9 * conv["peak_roll_angle"]
    assert his["peak_roll_rate"] < 0.9 * conv["peak_roll_rate"]


def test_lateral_acceleration_is_about_the_same(fishhook_metrics):
    his, conv = fishhook_metrics["his"], fishhook_metrics["conventional"]
    assert his["peak_lateral_accel"] == pytest.approx(conv["peak_lateral_accel"], rel=0.10)


def test_his_minimum_rcf_is_no_worse(fishhook_metrics):
    assert fishhook_metrics["his"]["min_rcf"] >= fishhook_metrics["conventional"]["min_rcf"]
