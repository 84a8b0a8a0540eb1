"""The built tyre_mf FMU: valid, equal to the module, clear errors, independent instances."""
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from conftest import TYRES
from fmus.tyre_mf.model import MagicFormula
from fmus.tyre_mf.tir import DEFAULT_TIR, read_tir

TNO = TYRES / "TNO_car205_60R15.tir"
INPUTS = ("Fz", "kappa", "alpha", "gamma", "Vx")
OUTPUTS = ("Fx", "Fy", "Mz")


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    from cosim.build import build_fmu

    return str(build_fmu("tyre_mf", build_dir=tmp_path_factory.mktemp("tyre_fmu")))


def run(fmu, start_values):
    """Simulate 3 steps; return (result, [(status, message)])."""
    log = []

    def logger(env, instance, status, category, message):
        log.append((status, message.decode()))

    try:
        result = simulate_fmu(fmu, stop_time=3e-3, step_size=1e-3, start_values=start_values,
                              logger=logger, debug_logging=True)
    except Exception:  # fmpy raises on the error status; the log says why
        result = None
    return result, log


def test_fmu_is_valid(fmu):
    assert validate_fmu(fmu) == []


@pytest.mark.parametrize("tir, side", [("", "left"), (str(TNO), "right")])
def test_fmu_outputs_equal_the_module(fmu, tir, side):
    inputs = {"Fz": 3500.0, "kappa": 0.02, "alpha": 0.03, "gamma": 0.01, "Vx": 20.0}
    result, log = run(fmu, {**inputs, "tir_file": tir, "side": side})
    assert result is not None, log
    expected = MagicFormula(read_tir(tir or DEFAULT_TIR), side).forces(*inputs.values())
    for name, value in zip(OUTPUTS, expected):
        assert abs(value) > 1.0
        assert result[name][0] == pytest.approx(value, rel=1e-12)     # after initialisation
        assert result[name][-1] == pytest.approx(value, rel=1e-12)


def test_missing_tir_file_is_an_error_naming_it(fmu, tmp_path):
    missing = tmp_path / "no_such_tyre.tir"
    result, log = run(fmu, {"tir_file": str(missing)})
    assert result is None
    errors = [m for status, m in log if status >= 3]
    assert any(str(missing) in m and "not found" in m for m in errors), log


def test_malformed_tir_file_error_names_the_line(fmu, tmp_path):
    bad = tmp_path / "bad.tir"
    bad.write_text(DEFAULT_TIR.read_text().replace("PKY1                     = -15",
                                                   "PKY1                     = -1 5"))
    result, log = run(fmu, {"tir_file": str(bad)})
    assert result is None
    assert any(str(bad) in m and "line" in m and "unexpected text '5'" in m
               for status, m in log if status >= 3), log


def test_positive_cornering_stiffness_is_logged_as_warning(fmu, tmp_path):
    odd = tmp_path / "odd_sign.tir"
    odd.write_text(DEFAULT_TIR.read_text().replace("PKY1                     = -15",
                                                   "PKY1                     = 15"))
    result, log = run(fmu, {"tir_file": str(odd), "Fz": 4000.0, "alpha": 0.05})
    assert result is not None
    assert any(status == 1 and "same sign as alpha" in m for status, m in log), log
    assert result["Fy"][-1] > 0.0


def test_four_instances_are_independent(fmu):
    md = read_model_description(fmu)
    unzipped = extract(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    setups = [("", "left"), (str(TNO), "right"), (str(TNO), "left"), ("", "right")]
    slaves = []
    for i, (tir, side) in enumerate(setups):
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"tyre{i}")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setString([vr["tir_file"], vr["side"]], [tir, side])
        s.exitInitializationMode()
        slaves.append(s)
    try:
        inputs = [(3000.0 + 500 * i, 0.01 * i, 0.02 - 0.01 * i, 0.01, 20.0) for i in range(4)]
        for s, x in zip(slaves, inputs):
            s.setReal([vr[n] for n in INPUTS], list(x))
        for s in slaves:
            s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
        for s, (tir, side), x in zip(slaves, setups, inputs):
            expected = MagicFormula(read_tir(tir or DEFAULT_TIR), side).forces(*x)
            assert s.getReal([vr[n] for n in OUTPUTS]) == pytest.approx(expected, rel=1e-12)
    finally:
        for s in slaves:
            s.terminate()
            s.freeInstance()


def test_non_finite_input_is_an_error(fmu):
    result, log = run(fmu, {"Fz": 4000.0, "alpha": float("nan")})
    assert result is None
    assert any("input alpha = nan is not finite" in m for status, m in log if status >= 3), log
