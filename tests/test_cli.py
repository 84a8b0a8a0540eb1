"""The command line as a user runs it: files, summary, one-line errors, nothing half-written."""
import numpy as np
import pytest

from cosim.cli import main


def test_fishhook_writes_csv_and_prints_summary(tmp_path, fmu_dir, capsys):
    out = tmp_path / "out"
    code = main(["fishhook", "--suspension", "conventional", "--out", str(out),
                 "--stop-time", "1.6", "--build-dir", str(fmu_dir)])
    assert code == 0
    printed = capsys.readouterr().out
    for metric in ("peak_roll_angle", "peak_lateral_accel", "min_rcf"):
        assert metric in printed
    csv = out / "fishhook_conventional.csv"
    header = csv.read_text().splitlines()[0].split(",")
    assert header[0] == "time"
    assert {"vehicle.roll", "vehicle.rcf", "tyre_fl.Fy", "suspension.strut_force_fl",
            "manoeuvre.steering_wheel_angle"} <= set(header)
    data = np.genfromtxt(csv, delimiter=",", skip_header=1)
    assert data[-1, 0] == pytest.approx(1.6)
    roll = data[:, header.index("vehicle.roll")]
    peak = float(printed.split("peak_roll_angle")[1].split()[0])
    assert np.degrees(np.abs(roll).max()) == pytest.approx(peak, rel=1e-3)
    assert [p.name for p in out.iterdir()] == ["fishhook_conventional.csv"]


@pytest.mark.parametrize("content, expected", [
    (None, "no such file"),
    ("[MODEL]\nFITTYP = 61\nPKY1 = -1 5\n", "line 3"),
])
def test_bad_tyre_file_is_one_line_and_writes_nothing(tmp_path, fmu_dir, capsys, content,
                                                      expected):
    tir = tmp_path / "bad.tir"
    if content is not None:
        tir.write_text(content)
    out = tmp_path / "out"
    code = main(["fishhook", "--tir", str(tir), "--out", str(out), "--stop-time", "0.1",
                 "--build-dir", str(fmu_dir)])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.startswith("error: ") and "\n" not in err and expected in err
    assert "Traceback" not in err
    assert not out.exists()
