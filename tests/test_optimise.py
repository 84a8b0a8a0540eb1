"""The optimiser (python -m cosim optimise): the loop end to end on Dask with real runs, failures
recorded, constraints, resume replaying the search, the search against sampling on a known
front, the hypervolume, the measures and the study file's errors."""
import json
import math
import shutil
import sys

import cloudpickle
import numpy as np
import pytest

from cosim import sweep
from cosim.cli import main as cli_main
from cosim.optimise import Search, compare, hypervolume, load_optimiser, optimise
from cosim.optimise.cli import example_text
from cosim.result import CAVITATION, Event, Result
from cosim.sweep.constraints import MEASURES, Constraint
from cosim.sweep.sampling import designs

# runners below are shipped to the worker processes by value (they cannot import this file)
cloudpickle.register_pickle_by_value(sys.modules[__name__])

MEAN_PRESSURE = 1.5e6    # Pa, the HIS default: a precharge above it fails when the run starts
STUDY = """
[study]
name = "small"
scenarios = ["fishhook", "bump"]
sampler = "lhs"
points = 8
seed = 3
metrics = ["fishhook.peak_roll_angle", "bump.peak_bounce_accel"]
handling = "fishhook.peak_roll_angle"
ride = "bump.peak_bounce_accel"
[optimiser]
batch = 4
[constraints]
"fishhook.cavitated" = { max = 0 }
"fishhook.peak_pressure" = { max = 1.8e6 }
[parameters]
hydraulics.precharge_pressure = { low = 3.0e5, high = 3.0e6 }
hydraulics.R_VA = { low = 1.0e9, high = 1.0e10, log = true }
[master]
step = 0.002                  # fixed: these tests are about the search, not the stepping
[scenario.fishhook]
start_time = 0.1
stop_time = 0.5
[scenario.bump]
start_time = 0.1
stop_time = 0.7
"""


@pytest.fixture(scope="module")
def cluster():
    """An existing cluster, used through --scheduler / scheduler=."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as c:
        yield c.scheduler_address


@pytest.fixture(scope="module")
def small(tmp_path_factory, fmu_dir, built):
    """The study run end to end through the command line on an embedded 2-worker cluster."""
    path = tmp_path_factory.mktemp("optimise") / "small.toml"
    path.write_text(STUDY)
    out = path.parent / "out"
    assert cli_main(["optimise", "--config", str(path), "--out", str(out), "--workers", "2",
                     "--build-dir", str(fmu_dir)]) == 0
    study = load_optimiser(path, built)
    lines = (out / sweep.RESULTS).read_text().splitlines(keepends=True)
    return study, path, out, lines, {r["run"]: r for r in sweep.Table(out / sweep.RESULTS,
                                                                      study).read()}


def test_every_design_is_recorded_the_first_batch_drawn_by_the_sampler(small):
    study, _, _, _, rows = small
    assert sorted(rows) == ["conventional", *(f"d000{k}" for k in range(8)), "his_baseline"]
    first = designs(study.parameters, "lhs", 4, 3)     # the sampler's, as a sweep draws them
    for k, values in enumerate(first):
        assert {a: rows[f"d000{k}"][a] for a in values} == values
    for k in range(8):
        p = rows[f"d000{k}"]["hydraulics.precharge_pressure"]
        r = rows[f"d000{k}"]["hydraulics.R_VA"]
        assert 3.0e5 <= p <= 3.0e6 and 1.0e9 <= r <= 1.0e10
    assert len({rows[f"d000{k}"]["hydraulics.precharge_pressure"] for k in range(8)}) == 8


def test_a_design_that_fails_is_recorded_and_the_search_goes_on(small):
    _, _, _, _, rows = small
    designs_ = [rows[f"d000{k}"] for k in range(8)]
    empty = [r for r in designs_ if r["hydraulics.precharge_pressure"] >= MEAN_PRESSURE]
    assert empty                                            # the LHS drew some of them
    for r in empty:
        assert r["status"] == "failed" and r["error"].count(
            "precharge_pressure") == 2                      # fishhook: ...; bump: ...
    for r in designs_:
        if r["status"] == "failed":       # also: an accumulator running empty in a run
            assert r["error"].startswith("fishhook: ") or r["error"].startswith("bump: ")
            assert r["fishhook.peak_roll_angle"] is None or r["bump.peak_bounce_accel"] is None
        else:
            assert r["status"] == "ok" and r["fishhook.peak_roll_angle"] > 0.0
            assert r["fishhook.cavitated"] in (0.0, 1.0)
            # the fishhook loads one side of each circuit: a chamber above the mean pressure
            assert r["fishhook.peak_pressure"] > MEAN_PRESSURE
    assert sum(r["status"] == "ok" for r in designs_) >= 3


def test_the_front_holds_the_feasible_designs_no_other_beats(small):
    study, _, out, _, rows = small
    summary = json.loads((out / sweep.SUMMARY).read_text())
    h, r = study.handling, study.ride
    feasible = [x for k, x in rows.items() if k.startswith("d") and x["status"] == "ok"
                and x["fishhook.cavitated"] == 0.0 and x["fishhook.peak_pressure"] <= 1.8e6]
    assert summary["runs"]["infeasible"] == sum(
        x["status"] == "ok" for k, x in rows.items() if k.startswith("d")) - len(feasible)
    front = {p["run"] for p in summary["pareto"]["front"]}
    for x in feasible:
        beaten = any(o[h] <= x[h] and o[r] <= x[r] and (o[h], o[r]) != (x[h], x[r])
                     for o in feasible)
        assert (x["run"] in front) == (not beaten)
    assert front <= {x["run"] for x in feasible}


def test_resume_continues_the_search_as_if_never_interrupted(small, cluster, fmu_dir, built,
                                                             tmp_path):
    """Cut after the reference cars, the first batch and one run of the second (and a line
    cut short): the resumed study proposes exactly the designs the uninterrupted one did."""
    study, path, out, lines, rows = small
    shutil.copytree(out, tmp_path / "out")
    table = tmp_path / "out" / sweep.RESULTS
    table.write_text("".join(lines[:8]) + lines[8][:30])
    kept = {r["run"]: r for r in sweep.Table(table, study).read()}
    assert len(kept) == 7
    outcome = optimise(study, tmp_path / "out", scheduler=cluster, build_dir=fmu_dir,
                       resume=True)
    assert outcome.executed == 3
    final = {r["run"]: r for r in sweep.Table(table, study).read()}
    assert sorted(final) == sorted(rows)
    for run, row in kept.items():
        assert final[run] == row
    for run, row in final.items():                 # the same designs, the same physics
        for column in (*(p.address for p in study.parameters), *study.outputs()):
            assert row[column] == rows[run][column]

    changed = path.parent / "changed.toml"
    changed.write_text(STUDY.replace("batch = 4", "batch = 2"))
    with pytest.raises(ValueError, match="changed"):
        optimise(load_optimiser(changed, built), tmp_path / "out", scheduler=cluster,
                 build_dir=fmu_dir, resume=True)


ZDT1 = """
[study]
name = "zdt1"
scenarios = ["fishhook", "bump"]
sampler = "sobol"
points = 32
seed = 1
references = false
metrics = ["fishhook.peak_roll_angle", "bump.peak_bounce_accel"]
ride = "bump.peak_bounce_accel"
[optimiser]
algorithm = "ALGORITHM"
batch = 8
[parameters]
hydraulics.precharge_pressure = { low = 3.0e5, high = 1.2e6 }
hydraulics.R_VA = { low = 1.0e9, high = 1.0e10, log = true }
"""


def zdt1(run, study, build_dir):
    """No simulation: ZDT1's two objectives of the design's positions in its ranges (front:
    u2 = 0, ride = 1 - sqrt(handling)); a design with u1 > 0.95 fails."""
    p, r = run.values["hydraulics.precharge_pressure"], run.values["hydraulics.R_VA"]
    u1, u2 = (p - 3.0e5) / 9.0e5, math.log(r / 1.0e9) / math.log(10.0)
    g = 1.0 + 9.0 * u2
    ok = u1 <= 0.95
    return {"run": run.id, "suspension": run.suspension, "status": "ok" if ok else "failed",
            "error": None if ok else "fishhook: u1 > 0.95", "wall_time": 0.0, "worker": "test",
            **study.shown(run), "fishhook.peak_roll_angle": u1 if ok else None,
            "bump.peak_bounce_accel": g * (1.0 - math.sqrt(u1 / g)) if ok else None}


def test_the_search_beats_sampling_on_a_known_front(cluster, fmu_dir, built, tmp_path):
    """For as many runs (32) as a Sobol' sweep of the same study, the TPE's front has the
    larger hypervolume on ZDT1, whose front is known; its failures are recorded."""
    path = tmp_path / "zdt1.toml"
    path.write_text(ZDT1.replace("ALGORITHM", "tpe"))
    study = load_optimiser(path, built)
    found = optimise(study, tmp_path / "found", scheduler=cluster, build_dir=fmu_dir,
                     runner=zdt1).rows
    sampled = sweep.run_study(sweep.load_study(path, built), tmp_path / "sampled",
                              scheduler=cluster, build_dir=fmu_dir, runner=zdt1).rows
    assert len(found) == len(sampled) == 32
    assert {r["status"] for r in found} <= {"ok", "failed"}
    assert all(r["bump.peak_bounce_accel"] is None for r in found if r["status"] == "failed")
    result = compare(study, found, sampled)
    assert result.hv_found > result.hv_sampled


def test_nsga2_beats_sampling_given_generations(built, tmp_path):
    """NSGA-II, the search loop without Dask: 16 generations of 16 on ZDT1 (at 32 runs it
    does not yet beat the Sobol' designs, the TPE does: docs/sweeps.md)."""
    path = tmp_path / "zdt1.toml"
    path.write_text(ZDT1.replace("ALGORITHM", "nsga2").replace("points = 32", "points = 256")
                    .replace("batch = 8", "batch = 16"))
    study = load_optimiser(path, built)
    search, rows = Search(study), {}
    for ids in study.batches():
        proposals = search.ask(ids)
        rows.update({run.id: zdt1(run, study, None) for _, run in proposals})
        search.tell(proposals, rows)
    sampled = sweep.load_study(path, built)
    result = compare(study, list(rows.values()), [zdt1(r, sampled, None)
                                                  for r in sampled.runs()])
    assert result.hv_found > result.hv_sampled


def test_hypervolume_is_the_area_the_points_dominate():
    ref = (1.0, 1.0)
    assert hypervolume([(0.2, 0.3)], ref) == pytest.approx(0.8 * 0.7)
    two = [(0.0, 0.5), (0.5, 0.0)]                           # 0.5 + 0.5 - the 0.25 overlap
    assert hypervolume(two, ref) == pytest.approx(0.75)
    assert hypervolume(two + [(0.6, 0.6), (1.2, 0.0), (0.5, 1.0)], ref) == \
        pytest.approx(0.75)                        # dominated, beyond or on the reference
    assert hypervolume(two[::-1], ref) == pytest.approx(0.75)
    assert hypervolume([], ref) == 0.0
    rng = np.random.default_rng(7)                 # against counting cells of a fine grid
    points = [tuple(p) for p in rng.random((15, 2))]
    n = 800
    centres = (np.arange(n) + 0.5) / n
    x, y = np.meshgrid(centres, centres)
    covered = np.zeros_like(x, dtype=bool)
    for px, py in points:
        covered |= (x >= px) & (y >= py)
    assert hypervolume(points, ref) == pytest.approx(covered.mean(), abs=3.0 / n)


def test_constraint_violation_is_relative_to_the_broken_limit():
    c = Constraint("bump.peak_pressure", low=1.0e6, high=1.0e7)
    assert c.violation(5.0e6) == 0.0 and c.violation(1.0e7) == 0.0
    assert c.violation(1.2e7) == pytest.approx(0.2)
    assert c.violation(5.0e5) == pytest.approx(0.5)
    assert c.violation(None) == math.inf
    assert Constraint("fishhook.cavitated", high=0.0).violation(1.0) == 1.0


def test_measures_of_a_run():
    t = np.linspace(0.0, 1.0, 5)
    columns = ["suspension.p_top_fl", "suspension.p_accumulator_1", "vehicle.strut_displacement_fl",
               "vehicle.strut_displacement_rr", "vehicle.roll"]
    data = np.column_stack([[1.5e6, 2.0e6, 1.0e6, 1.5e6, 1.5e6], [1.5e6, 1.6e6, 1.4e6, 1.5e6, 3e3],
                            [0.0, 0.01, -0.02, 0.0, 0.0], [0.0, -0.04, 0.03, 0.0, 0.0],
                            [0.0, 0.5, -0.9, 0.0, 0.0]])
    result = Result(t, columns, data)
    assert MEASURES["peak_pressure"].evaluate(result) == 2.0e6
    assert MEASURES["min_pressure"].evaluate(result) == 3e3
    assert MEASURES["peak_strut_travel"].evaluate(result) == 0.04   # extension counts too
    assert MEASURES["cavitated"].evaluate(result) == 0.0
    result.events.append(Event(CAVITATION, "suspension", 0.5, "cavitated"))
    assert MEASURES["cavitated"].evaluate(result) == 1.0
    assert MEASURES["peak_pressure"].evaluate(Result(t, ["vehicle.roll"], data[:, 4:])) is None


def test_example_study_serves_both_commands(built, tmp_path, capsys):
    assert cli_main(["optimise", "--example"]) == 0
    assert capsys.readouterr().out == example_text()
    path = tmp_path / "example.toml"
    path.write_text(example_text())
    study = load_optimiser(path, built)
    assert (study.algorithm, study.batch, study.points) == ("tpe", 4, 64)
    assert study.handling == "fishhook.peak_roll_angle" and study.constraints
    assert study.ride == "random_road.rms_bounce_accel_wk"      # ISO 2631-1 on a class C road
    sampled = sweep.load_study(path, built)              # the sweep samples as many designs
    assert len(sampled.runs()) == len(study.runs()) == 66


@pytest.mark.parametrize("change, message", [
    (("batch = 4", "batch = 4\npopulation = 3"), r"\[optimiser\] unknown key 'population'"),
    (("batch = 4", "batch = 4\nalgorithm = \"cmaes\""), "algorithm = 'cmaes' must be one of"),
    (("batch = 4", "batch = 1"), "batch = 1 must be an integer from 2 to the study's points"),
    (("batch = 4", "batch = 9"), "batch = 9 must be an integer from 2"),
    ((('sampler = "lhs"', 'sampler = "sobol"'), ("batch = 4", "batch = 3")),
     "batch = 3: the first batch is drawn with Sobol"),
    (('ride = "bump.peak_bounce_accel"', ""), "ride: the optimiser's objectives"),
    (('"fishhook.cavitated" = { max = 0 }', '"fishhook.bubbles" = { max = 0 }'),
     "unknown metric or measure 'bubbles'"),
    (('"fishhook.cavitated" = { max = 0 }', '"fishhook.cavitated" = { max = true }'),
     "max = True must be a finite number"),
    (('"fishhook.cavitated" = { max = 0 }', '"fishhook.cavitated" = { min = 1, max = 0 }'),
     "min = 1 must be below max = 0"),
    (('"fishhook.cavitated" = { max = 0 }', '"fishhook.cavitated" = { below = 0 }'),
     r"give \{ min = ... \}"),
])
def test_study_errors_name_the_setting(built, tmp_path, change, message):
    path, text = tmp_path / "s.toml", STUDY
    for old, new in change if isinstance(change[0], tuple) else [change]:
        text = text.replace(old, new)
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        load_optimiser(path, built)
    assert str(info.value).startswith(f"{path}: ") and "\n" not in str(info.value)


def test_the_optimiser_evaluates_any_number_of_designs(built, tmp_path):
    """Its sampler draws only the first batch: 12 Sobol'-started designs are a study, not a
    sweep (Sobol' points balance only for a power of 2)."""
    path = tmp_path / "s.toml"
    path.write_text(STUDY.replace('sampler = "lhs"\npoints = 8', 'sampler = "sobol"\npoints = 12'))
    assert [r.id for r in load_optimiser(path, built).runs()][-1] == "d0011"
    with pytest.raises(ValueError, match="points = 12: Sobol' points keep their balance"):
        sweep.load_study(path, built)


def test_a_grid_cannot_start_a_search_and_the_conventional_car_has_no_pressures(built,
                                                                                tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(STUDY.replace('sampler = "lhs"\npoints = 8', 'sampler = "grid"')
                    .replace("{ low = 1.0e9, high = 1.0e10, log = true }", "{ values = [1e9] }")
                    .replace("{ low = 3.0e5, high = 3.0e6 }", "{ values = [3e5, 6e5] }")
                    .replace("batch = 4", "batch = 2"))
    with pytest.raises(ValueError, match="points"):
        load_optimiser(path, built)
    path.write_text(STUDY.replace('name = "small"', 'name = "small"\nsuspension = "conventional"')
                    .replace("hydraulics.precharge_pressure", "damper.damping_front")
                    .replace("{ low = 3.0e5, high = 3.0e6 }", "{ low = 1e3, high = 3e3 }")
                    .replace("hydraulics.R_VA = { low = 1.0e9, high = 1.0e10, log = true }", ""))
    with pytest.raises(ValueError, match="the conventional car has no hydraulics"):
        load_optimiser(path, built)
