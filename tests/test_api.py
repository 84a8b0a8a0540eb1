"""The Python API (cosim.api): every registered scenario reachable, typed one-line errors that
are the command line's, runs that save and load whole, comparisons that are the CLI's table."""
import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

import cosim
from cosim import api
from cosim.cli import main
from cosim.scenarios import SCENARIO_TYPES
from cosim.system import SUSPENSIONS

SHORT = {"start_time": 0.2, "stop_time": 1.0}     # every scenario's input has begun by then


@pytest.fixture(scope="module")
def pair(fmu_dir):
    """The HIS and the conventional car on a short fishhook, from one setup."""
    setup = cosim.setup("fishhook", build_dir=fmu_dir, **SHORT)
    return {s: setup.run(s) for s in setup.suspensions}


# the stop time [s] of the scenarios whose metrics judge the manoeuvre whole (the FMVSS 126
# runs, the ramp's fit over 1-2 m/s2): a second of it is not enough to judge
JUDGED = {"slowly_increasing_steer": 3.0, "sine_with_dwell": 4.0, "steady_state_ramp": 3.0}


@pytest.mark.parametrize("name", list(SCENARIO_TYPES))
def test_every_registered_scenario_runs_from_the_api(fmu_dir, name):
    stop = JUDGED.get(name, SHORT["stop_time"])
    run = cosim.simulate(name, "conventional", build_dir=fmu_dir, **{**SHORT, "stop_time": stop})
    scenario = SCENARIO_TYPES[name]
    assert run.scenario.name == name and run.settings["scenario"]["stop_time"] == stop
    assert run.data.index[0] == 0.0 and run.data.index[-1] == pytest.approx(stop)
    assert list(run.metrics) == [m.name for m in scenario.metrics]
    for m in scenario.metrics:                  # each metric is its column's, in SI units
        if m.kind == "run":                     # or a quantity of the whole run: its function's
            assert run.metrics[m.name] == m.of(run.result, run.scenario)
            continue
        column = run.data[m.column].to_numpy()
        expected = np.abs(column).max() if m.kind == "max_abs" else column.min()
        assert run.metrics[m.name] == expected
        assert run.units[m.column] == m.unit
    assert run.data.attrs["units"] == run.units


def test_an_unknown_scenario_names_every_registered_one(fmu_dir):
    with pytest.raises(api.InputError) as info:
        cosim.simulate("slalom", build_dir=fmu_dir)
    assert str(info.value) == (f"scenario = 'slalom' is not one of "
                               f"{', '.join(SCENARIO_TYPES)}")


def _cli_error(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1
    return err.removeprefix("error: ").strip()


@pytest.mark.parametrize("inputs, argv", [
    ({"preset": "sporty"}, ["--preset", "sporty"]),
    ({"tir": "missing.tir"}, ["--tir", "missing.tir"]),
    ({"record": "vehicel.*"}, ["--record", "vehicel.*"]),
    ({"stop_time": 0.5, "start_time": 1.0}, ["--stop-time", "0.5"]),
    ({"master": {"step": 0.3}}, ["--step", "0.3"]),
])
def test_input_errors_are_the_command_lines_one_line_messages(tmp_path, fmu_dir, capsys, inputs,
                                                              argv):
    with pytest.raises(api.InputError) as info:
        cosim.simulate("fishhook", "conventional", build_dir=fmu_dir, **inputs)
    assert isinstance(info.value, ValueError) and "\n" not in str(info.value)
    out = tmp_path / "out"
    assert str(info.value) == _cli_error(capsys, ["fishhook", "--suspension", "conventional",
                                                 *argv, "--out", str(out),
                                                 "--build-dir", str(fmu_dir)])
    assert not out.exists()


@pytest.mark.parametrize("inputs, expected", [
    ({"hydraulics": {"precharge_pressure": -1.0}},
     "[hydraulics] precharge_pressure = -1.0 Pa is outside the allowed range"),
    ({"vehicle": {"sprung_mas": 1.0}}, "[vehicle] unknown parameter 'sprung_mas'"),
    ({"hydraulics": 5.0}, "hydraulics = 5.0 must be a mapping of parameters to values"),
    ({"handwheel_amplitude": "big"}, "fishhook: handwheel_amplitude = 'big' must be a finite"),
    ({"speed": 20.0}, "fishhook: unknown setting 'speed'; known: the options forward_speed"),
    ({"master": {"stp": 1e-3}}, "unknown master setting 'stp'; known: step"),
    ({"master": {"algorithm": "newton"}}, "algorithm = 'newton' must be one of jacobi"),
])
def test_bad_parameters_are_refused_before_anything_runs(fmu_dir, inputs, expected):
    with pytest.raises(api.InputError) as info:
        cosim.setup("fishhook", build_dir=fmu_dir, **inputs)
    assert str(info.value).startswith(expected) and "\n" not in str(info.value)


def test_a_run_that_fails_is_a_simulation_error(fmu_dir):
    """A precharge above the mean pressure: the HIS FMU refuses to initialise."""
    with pytest.raises(api.SimulationError) as info:
        cosim.simulate("fishhook", "his", hydraulics={"precharge_pressure": 1.6e6},
                       build_dir=fmu_dir, **SHORT)
    assert str(info.value).startswith("suspension: ") and "\n" not in str(info.value)


def test_a_saved_run_loads_with_its_data_units_settings_and_provenance(pair, tmp_path):
    his = pair["his"]
    path = his.save(tmp_path / "his.parquet")
    back = cosim.load(path)
    pd.testing.assert_frame_equal(back.data, his.data, check_exact=True)
    assert back.units == his.units and back.descriptions == his.descriptions
    assert back.settings == json.loads(json.dumps(his.settings))
    assert back.metrics == his.metrics and back.notes == his.notes
    assert back.events == his.events and back.switches == his.switches
    assert back.fmus == his.fmus and all(len(h) == 64 for h in back.fmus.values())
    assert back.summary()["package_version"] == his.summary()["package_version"]
    assert back.summary()["created"] == his.summary()["created"]    # provenance kept as saved
    assert back.scenario == his.scenario                            # rebuilt from its settings
    assert back.data.attrs["units"]["vehicle.roll"] == "rad"
    with pytest.raises(api.InputError, match="a run is saved as .parquet"):
        his.save(tmp_path / "his.csv")


def test_compare_is_the_command_lines_table(pair, fmu_dir, tmp_path, capsys):
    """The CLI's run of the same settings prints exactly compare()'s table; its CSV result set
    loads back as the same runs (10 digits) with the units from the summary."""
    out = tmp_path / "out"
    assert main(["fishhook", "--start-time", "0.2", "--stop-time", "1.0", "--format", "csv",
                 "--no-plots", "--out", str(out), "--build-dir", str(fmu_dir)]) == 0
    printed = capsys.readouterr().out
    comparison = cosim.compare(pair["his"], pair["conventional"])
    assert str(comparison) in printed
    table = comparison.table
    m = SCENARIO_TYPES["fishhook"].metrics[0]
    his, conv = (pair[s].metrics[m.name] for s in ("his", "conventional"))
    assert table.loc[m.name, "his"] == his * m.display_scale
    assert table.loc[m.name, "difference_percent"] == pytest.approx((his - conv) / conv * 100)
    loaded = cosim.load(out / "fishhook")
    assert list(loaded) == list(SUSPENSIONS)
    for car, run in loaded.items():
        assert np.allclose(run.data.to_numpy(), pair[car].data.to_numpy(), rtol=1e-9, atol=1e-12)
        assert run.units == pair[car].units and run.metrics == pair[car].metrics
    same = cosim.compare(pair["his"], loaded["his"])
    assert list(same.values) == ["his (1)", "his (2)"]
    assert (same.table["difference_percent"].abs() < 1e-6).all()


def test_record_keeps_the_matches_and_the_columns_of_the_metrics_and_figures(pair, fmu_dir):
    run = cosim.simulate("fishhook", "his", record="suspension.p_*,tyre_fl.F?",
                         build_dir=fmu_dir, **SHORT)
    full = pair["his"]
    read = {m.column for m in run.scenario.metrics} | {f.column for f in run.scenario.figures}
    expected = [c for c in full.data.columns
                if c.startswith("suspension.p_") or c in ("tyre_fl.Fx", "tyre_fl.Fy")
                or c in read]
    assert list(run.data.columns) == expected
    assert run.metrics == full.metrics                  # from the whole run, not the selection
    assert run.summary()["record"] == ["suspension.p_*", "tyre_fl.F?"]
    pd.testing.assert_frame_equal(run.data, full.data[expected], check_exact=True)


def test_plot_draws_the_columns_with_their_units(pair):
    his, conv = pair["his"], pair["conventional"]
    ax = his.plot("vehicle.roll", "vehicle.yaw_rate")
    conv.plot("vehicle.roll", ax=ax)
    labels = [line.get_label() for line in ax.get_lines()]
    assert labels == ["his: vehicle.roll [rad]", "his: vehicle.yaw_rate [rad/s]",
                      "conventional: vehicle.roll [rad]"]
    assert np.array_equal(ax.get_lines()[2].get_ydata(), conv.data["vehicle.roll"].to_numpy())
    with pytest.raises(api.InputError, match="'vehicle.rol' was not recorded"):
        his.plot("vehicle.rol")


def test_importing_cosim_loads_neither_pandas_nor_fmpy():
    code = "import cosim, sys; print(sorted({'pandas', 'fmpy', 'pyarrow'} & set(sys.modules)))"
    printed = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             check=True).stdout
    assert printed.strip() == "[]"
    assert callable(cosim.simulate)                                   # the API on first use


def test_a_scenarios_master_defaults_lie_under_the_config_file_and_the_caller(fmu_dir,
                                                                               tmp_path):
    """The FMVSS 126 runs default to the fixed step (FMVSS126_MASTER), the others to the
    error control; a config file's [master] and the caller's settings are layered on top,
    each selecting its own way of stepping, and the summary records what was in effect."""
    from cosim.scenarios import FMVSS126_MASTER
    from cosim.settings import FIXED_STEP

    assert FMVSS126_MASTER == {"step": FIXED_STEP}
    for name in ("sine_with_dwell", "slowly_increasing_steer"):
        assert cosim.setup(name, build_dir=fmu_dir).master.step == FIXED_STEP
    assert cosim.setup("fishhook", build_dir=fmu_dir).master.error_controlled
    config = tmp_path / "ec.toml"
    config.write_text("[master]\ntolerance = 3e-4\n")
    by_file = cosim.setup("sine_with_dwell", config=config, build_dir=fmu_dir).master
    assert by_file.error_controlled and by_file.tolerance == 3e-4
    by_caller = cosim.setup("sine_with_dwell", config=config, build_dir=fmu_dir,
                            master={"step": 1e-3}).master
    assert by_caller.step == 1e-3
    assert cosim.setup("sine_with_dwell", build_dir=fmu_dir,
                       master={"max_step": 5e-3}).master.error_controlled
    setup = cosim.setup("sine_with_dwell", build_dir=fmu_dir)
    assert setup.settings()["master"]["step"] == FIXED_STEP
    assert cosim.setup("random_road", build_dir=fmu_dir).master.step == FIXED_STEP


def test_a_sweep_takes_the_scenarios_master_defaults_under_its_own(tmp_path):
    """A study's run on a scenario with its own master defaults (the random road's fixed
    2 ms) gets them, under the study's [master]; the other scenarios keep the error control."""
    from cosim.scenarios import RANDOM_ROAD_MASTER
    from cosim.settings import FIXED_STEP
    from cosim.sweep.study import Study

    assert RANDOM_ROAD_MASTER == {"step": FIXED_STEP}
    assert Study.master("random_road", {}).step == FIXED_STEP
    assert Study.master("fishhook", {}).error_controlled
    assert Study.master("random_road", {"master": {"tolerance": 2e-3}}).error_controlled
    assert Study.master("fishhook", {"master": {"step": 5e-4}}).step == 5e-4
