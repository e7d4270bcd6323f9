"""The benchmark's sampling arithmetic (no timing is asserted: the clock is simulated)."""

import bench.perf as perf


def test_a_sample_repeats_the_study_until_its_minimum_duration(monkeypatch):
    clock = {"now": 100.0}
    calls = []

    def fake_sweep(cfg, jobs):
        calls.append(jobs)
        clock["now"] += 3.0  # each run of the study takes 3 s on the simulated clock
        return len(calls)

    monkeypatch.setattr(perf, "run_sweep", fake_sweep)
    res, seconds, runs = perf._sampled(None, 2, 10.0, clock=lambda: clock["now"])
    assert (runs, seconds, res) == (4, 3.0, 4)  # 3, 6, 9 s are short of 10; 12 s is not
    assert calls == [2, 2, 2, 2]
    calls.clear()
    assert perf._sampled(None, 1, 0.0, clock=lambda: clock["now"])[1:] == (3.0, 1)  # --quick


def test_a_measuring_child_reports_its_own_peak_not_its_parents():
    """The children that measure peak memory report their own address space's peak: a child
    that allocates 40 MiB under a parent holding 300 MiB more reports about 40 MiB plus the
    interpreter, not the parent's size (``ru_maxrss`` is carried over from the parent)."""
    import subprocess
    import sys

    import numpy as np

    ballast = np.ones(300 * 2**20 // 8)  # touched: resident in this process
    child = perf._PEAK + "import numpy as np\nx = np.ones(40 * 2**20 // 8)\nprint(_peak_kib())\n"
    out = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True, check=True)
    peak_mib = int(out.stdout.split()[-1]) / 1024
    assert 40 < peak_mib < 40 + 120, peak_mib
    assert ballast.sum() > 0


def test_an_interrupted_identify_benchmark_leaves_no_scratch(tmp_path, monkeypatch):
    """Its records go into a scratch directory that is removed however it ends."""
    import subprocess
    import tempfile

    import pytest

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))

    def interrupted(*a, **k):
        assert list(tmp_path.glob("mstd-id-*/record_*.npy"))  # the record is in the scratch
        raise KeyboardInterrupt

    monkeypatch.setattr(subprocess, "run", interrupted)
    with pytest.raises(KeyboardInterrupt):
        perf.identify_speed(samples=(500,), channels=(1,), order=4, repeats=1)
    assert list(tmp_path.iterdir()) == []


def _tiny_ambient(**estimate):
    from bench.config import parse_config

    return parse_config({
        "name": "tiny-ambient",
        "signal": {"excitation": "ambient", "samples": 600, "dt": 0.2, "frequency_unit": "rad/s",
                   "modes": [{"frequency": 1.0, "damping": 0.02},
                             {"frequency": 1.2, "damping": 0.02}]},
        "sweep": {"columns": [6, 9], "snr_db": [10.0, 0.0], "realisations": 3, "seed": 2},
        "estimate": {"methods": ["next-era", "next-mstd", "ssi-cov", "ssi-dat"], "order": 4,
                     "reference": "next-mstd", **estimate}})


def test_the_ambient_loop_and_batched_paths_give_the_runs_poles():
    """Oracle: both are the run's own estimates (bench.sweep's records, the fast kernels)."""
    import numpy as np

    from bench.kernels.ambient import estimate_ambient
    from bench.sweep import records

    cfg = _tiny_ambient()
    loop, batched = perf._ambient_poles(cfg, False), perf._ambient_poles(cfg, True)
    y = records(cfg, 0, 3)
    for j, c in enumerate(cfg.sweep.columns):
        run = estimate_ambient(y, c, 4, tuple(loop), None, 2 * c + 1)
        for m in loop:
            np.testing.assert_array_equal(batched[m][:, :, j], run[m].poles)
    gap, nans = perf._largest_pole_gap(batched, loop)
    assert gap < 1e-9 and nans == 0


def test_the_ambient_section_rows(monkeypatch):
    """The section's rows for a tiny grid, one round, no minimum duration (nothing timed is
    asserted): the loop, batched and simulation rows, and one row per installed OMA peer
    beside ours."""
    from bench import peers

    lines = []
    rows = perf.ambient(_tiny_ambient(), lines.append, repeats=1, min_seconds=0.0, peer_records=2)
    amb = {r["variant"]: r for r in rows if r["section"] == "ambient"}
    assert set(amb) == {"loop", "batched", "simulation"}
    assert amb["batched"]["estimates"] == 4 * 2 * 2 * 3 and amb["batched"]["max_abs_diff_poles"] < 1e-9
    installed = [n for n, p in peers.PEERS.items() if p.excitations == ("ambient",)
                 and peers.available(n)]
    got = [r["variant"] for r in rows if r["section"] == "ambient_peers"]
    assert got == ["ours", *installed]
    table = perf.table(rows)
    assert (table[table.section == "ambient"].speedup_vs_loop > 0).all()
