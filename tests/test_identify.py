"""`mstd-bench identify` on a user's file, and ERA against python-control."""

import json

import numpy as np
import pytest
from conftest import note_signal
from typer.testing import CliRunner

import bench
import bench.kernels
from bench.cli import app

runner = CliRunner()


@pytest.fixture
def record(tmp_path):
    sig = note_signal()
    t = np.arange(sig.samples) * sig.dt
    path = tmp_path / "rec.csv"
    np.savetxt(path, np.column_stack([t, sig.clean(), 0.5 * sig.clean()]), delimiter=",",
               header="time,a,b", comments="")
    return path, sig


def test_identify_table_recovers_the_modes(record):
    path, sig = record
    res = runner.invoke(app, ["identify", str(path), "--time-column", "1", "--format", "csv"])
    assert res.exit_code == 0, res.output
    lines = res.output.strip().splitlines()
    assert lines[0] == "channel,mode,frequency_hz,damping"
    rows = [ln.split(",") for ln in lines[1:]]
    assert [r[0] for r in rows] == ["a", "a", "b", "b"]
    for r in rows:
        k = int(r[1]) - 1
        assert float(r[2]) == pytest.approx(sig.frequency_hz[k], rel=1e-9)
        assert float(r[3]) == pytest.approx(sig.damping[k], rel=1e-8)


def test_identify_json_and_npy_and_plot(tmp_path):
    sig = note_signal()
    npy = tmp_path / "y.npy"
    np.save(npy, sig.clean())
    png = tmp_path / "sv.png"
    res = runner.invoke(app, ["identify", str(npy), "--dt", "0.2", "--format", "json",
                              "--method", "era", "--columns", "80", "--plot", str(png)])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["columns"] == 80 and out["method"] == "era"
    modes = out["channels"][0]["modes"]
    np.testing.assert_allclose([m["frequency_hz"] for m in modes], sig.frequency_hz, rtol=1e-9)
    sv = out["channels"][0]["singular_values"]
    assert sv[3] > 1e8 * sv[4]  # the drop after the order
    assert png.stat().st_size > 0


def test_identify_table_prints_singular_values(record):
    path, _ = record
    res = runner.invoke(app, ["identify", str(path), "--time-column", "1"])
    assert res.exit_code == 0 and "leading singular values" in res.output
    assert "channel a" in res.output and "channel b" in res.output


@pytest.mark.parametrize(("content", "args", "needle"), [
    ("1.0\n2.0\nabc\n", ["--dt", "0.1"], "row 3, column 1: 'abc' is not a number"),
    ("1.0\nnan\n2.0\n", ["--dt", "0.1"], "NaN or infinity"),
    ("1.0;2.0\n3.0;4.0\n", ["--dt", "0.1"], "pass --delimiter ';'"),
    ("1.0,2.0\n3.0\n", ["--dt", "0.1"], "row 2 has 1 fields, expected 2"),
    ("\n".join(["1.0"] * 6) + "\n", ["--dt", "0.1"], "both sides must be >= --order 4"),
    ("\n".join(["1.0"] * 30) + "\n", [], "--dt is required"),
    ("0,1\n0.1,2\n0.3,3\n", ["--time-column", "1"], "not uniformly increasing"),
    ("0,1\n0.1,2\n", ["--time-column", "3"], "the file has 2 columns"),
    ("time,y\n", ["--dt", "0.1"], "a header but no data rows"),
])
def test_malformed_files_exit_2_with_a_message(tmp_path, content, args, needle):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    res = runner.invoke(app, ["identify", str(path), *args])
    assert res.exit_code == 2, res.output
    assert needle in res.output and "Traceback" not in res.output


def test_missing_file_and_bad_options(tmp_path):
    res = runner.invoke(app, ["identify", str(tmp_path / "none.csv"), "--dt", "0.1"])
    assert res.exit_code == 2 and "no such file" in res.output
    (tmp_path / "y.csv").write_text("\n".join(["1.0"] * 50))
    for args, needle in ((["--method", "svd"], "--method"), (["--order", "3"], "--order"),
                         (["--format", "xml"], "--format")):
        res = runner.invoke(app, ["identify", str(tmp_path / "y.csv"), "--dt", "0.1", *args])
        assert res.exit_code == 2 and needle in res.output


def test_era_agrees_with_python_control():
    control = pytest.importorskip("control", reason="python-control is not installed")
    sig = note_signal()
    rng = np.random.default_rng([7, 7])
    y = sig.clean() + sig.noise_sigma(10.0) * rng.standard_normal(sig.samples)
    m, n = 90, 80  # python-control: m block rows, n columns of Hf, built from y[1:]
    sysd, s_ctrl = control.eigensys_realization(y[: m + n + 1], r=4, m=m, n=n)
    # its Hankel drops sample 0: H[i, j] = y[1 + i + j]; ours of y[1 : m+n+1] with c = n is the same
    ours = bench.kernels.era(y[1: m + n + 1], n, 4)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(sysd.A)),
                               np.sort_complex(ours.poles), rtol=1e-10)
    np.testing.assert_allclose(s_ctrl[:10], ours.singular_values[:10], rtol=1e-10)
