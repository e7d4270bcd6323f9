"""The committed results are what the current code and configs produce: same study hash, finished,
and tables consistent with their own manifest (regenerate with the project's commands otherwise)."""

import json

import numpy as np
import pandas as pd
import pytest

from bench.config import load_config

from .helpers import ROOT

RUNS = {"fig1": "fig1", "fig1-hz": "fig1-hz", "fig1-10k": "fig1-10k", "methods": "methods",
        "mimo": "mimo", "baselines/smoke": "smoke", "ambient": "ambient"}


@pytest.mark.parametrize(("run", "config"), RUNS.items())
def test_committed_run_matches_its_config(run, config):
    d = ROOT / "results" / run
    manifest = json.loads((d / "manifest.json").read_text())
    cfg = load_config(ROOT / "configs" / f"{config}.toml")
    assert manifest["status"] == "complete"
    assert manifest["study_hash"] == cfg.study_hash(), (
        f"results/{run} is stale: regenerate it with mstd-bench run configs/{config}.toml")
    summary = pd.read_csv(d / "summary.csv")
    expect = (len(cfg.sweep.snr_db) * len(cfg.sweep.columns) * len(cfg.estimate.methods)
              * len(cfg.signal.modes))
    assert len(summary) == expect and (summary.realisations == cfg.sweep.realisations).all()
    for name in ("differences.csv", "trends.csv", "fig1.png"):
        assert (d / name).stat().st_size > 0


def test_committed_peers_run_is_our_eras_tables():
    """results/peers: complete, the whole grid, and every peer's table our ERA's to rounding (its
    study hash carries the peers' versions, which a fresh install may move on from)."""
    d = ROOT / "results" / "peers"
    cfg = load_config(ROOT / "configs" / "peers.toml")
    assert json.loads((d / "manifest.json").read_text())["status"] == "complete"
    s = pd.read_csv(d / "summary.csv").set_index(["snr_db", "columns", "mode"])
    era = s[s.method == "era"]
    assert len(era) == len(cfg.sweep.snr_db) * len(cfg.sweep.columns) * len(cfg.signal.modes)
    for peer in ("control-era", "pydmd-hankel", "pyyeti-era"):
        other = s[s.method == peer]
        assert other.index.equals(era.index) and (other.failures == era.failures).all()
        for col in ("mean_damping", "rms_damping", "mean_frequency_hz", "rms_frequency_hz"):
            assert (other[col] - era[col]).abs().max() < 1e-13, (peer, col)


def test_committed_leaderboard_covers_every_scenario_and_method():
    from bench.shipped import names

    d = ROOT / "results" / "suite"
    board = pd.read_csv(d / "leaderboard.csv")
    scenarios = [n.removeprefix("suite/") for n in names() if n.startswith("suite/")]
    assert sorted(board.scenario.unique()) == sorted(scenarios)
    per = board.groupby("scenario").method.nunique()
    assert (per == board.method.nunique()).all()  # every method in every scenario (n/a or ok)
    from bench.suite import row_status

    for s in scenarios:
        assert json.loads((d / s / "manifest.json").read_text())["status"] == "complete"
        # every row that ran is its scenario's own tables: the rates, the status by its rule, and
        # RMS and bias over sqrt(CRB) where the bound is informative (empty where it is not)
        summary = pd.read_csv(d / s / "summary.csv").set_index(["method", "mode"])
        rows = board[(board.scenario == s) & ~board.status.str.startswith("not applicable")
                     ].set_index(["method", "mode"])
        assert len(rows) == len(summary)
        mine = summary.loc[rows.index]
        resolved = mine.realisations - mine.failures - mine.misidentified
        assert np.allclose(rows.failure_rate, mine.failures / mine.realisations, rtol=0)
        assert np.allclose(rows.misidentified_rate, mine.misidentified / mine.realisations, rtol=0)
        assert np.allclose(rows.resolution_rate, resolved / mine.realisations, rtol=1e-15)
        assert list(rows.status) == [row_status(r, w, n, bool(b)) for r, w, n, b in zip(
            mine.realisations, mine.misidentified, resolved, mine.bound_informative, strict=True)]
        info = (mine.bound_informative == 1).to_numpy()
        assert np.allclose(rows.rms_over_crb[info], mine.efficiency_damping[info], rtol=1e-12,
                           equal_nan=True)
        assert np.allclose(rows.bias_over_crb[info], (mine.bias_damping / mine.crb_damping)[info],
                           rtol=1e-12, equal_nan=True)
        assert rows.rms_over_crb[~info].isna().all()
    assert (d / "leaderboard.png").stat().st_size > 0


@pytest.mark.parametrize("name", ["asymptotic", "asymptotic-sigma"])
def test_committed_asymptotic_runs_judge_c5_as_the_readme_says(name):
    """results/asymptotic*: the shipped study, every point, and its claims.csv what the claims
    code gives on its tables (C1-C4 n/a on a swept study; C5 fails in both readings)."""
    from bench.claims import judge, verdicts

    d = ROOT / "results" / name
    manifest = json.loads((d / "manifest.json").read_text())
    cfg = load_config(ROOT / "configs" / f"{name}.toml")
    assert manifest["status"] == "complete" and manifest["study_hash"] == cfg.study_hash(), (
        f"results/{name} is stale: regenerate it with mstd-bench run configs/{name}.toml")
    summary = pd.read_csv(d / "summary.csv")
    differences = pd.read_csv(d / "differences.csv")
    assert sorted(summary.samples.unique()) == [100, 200, 400, 800, 1600, 3200]
    assert len(summary) == cfg.n_points * len(cfg.estimate.methods) * len(cfg.signal.modes)
    claims = pd.read_csv(d / "claims.csv", keep_default_na=False)
    fresh = judge(manifest["config"], summary, differences, pd.read_csv(d / "trends.csv"))
    assert list(claims.verdict) == list(fresh.verdict)
    v = verdicts(fresh, cfg.sweep.snr_db[0]).set_index("claim").verdict
    assert list(v) == ["n/a"] * 4 + ["fails"]


def test_committed_ambient_peers_run_is_ours_where_the_algorithm_is():
    """results/peers-ambient: pyOMA2's SSI-dat is our ssi-dat and koma's covssi (one output) our
    ssi-cov, cell for cell to rounding; pyOMA2's SSI-cov estimates the covariances from the data
    Hankel matrix (each lag from the same N - L products, bench/peers.py), a different estimate:
    where every realisation paired, its paired mean and RMS differences from ssi-cov are within a
    tenth of ssi-cov's spread, and not zero."""
    d = ROOT / "results" / "peers-ambient"
    manifest = json.loads((d / "manifest.json").read_text())
    assert manifest["status"] == "complete"
    # the study as the run recorded it (loading the config would need every peer installed)
    sweep, signal, methods = (manifest["config"][k] for k in ("sweep", "signal", "estimate"))
    realisations = sweep["realisations"]
    s = pd.read_csv(d / "summary.csv").set_index(["snr_db", "columns", "mode"])
    cells = len(sweep["snr_db"]) * len(sweep["columns"]) * len(signal["modes"])
    assert (s.method.value_counts() == cells).all() and set(s.method) == set(methods["methods"])
    stats = ("mean_damping", "rms_damping", "mean_frequency_hz", "rms_frequency_hz")
    for peer, ours in (("pyoma2-ssi-dat", "ssi-dat"), ("koma-covssi", "ssi-cov")):
        a, b = s[s.method == peer], s[s.method == ours]
        assert (a.failures == b.failures).all() and (a.misidentified == b.misidentified).all()
        for col in stats:
            assert (a[col] - b[col]).abs().max() < 1e-12, (peer, col)
    diff = pd.read_csv(d / "differences.csv").set_index(["snr_db", "columns", "mode"])
    other = diff[(diff.method == "pyoma2-ssi-cov") & (diff.reference == "ssi-cov")]
    full = other[other.paired == realisations]
    assert len(full) >= cells // 2
    ref = s[s.method == "ssi-cov"].loc[full.index]
    assert (full.diff_mean_damping.abs() < 0.1 * ref.std_damping).all()
    assert (full.diff_rms_damping.abs() < 0.1 * ref.rms_damping).all()
    assert (full.diff_mean_frequency_hz.abs() < 0.1 * ref.std_frequency_hz).all()
    assert full.diff_mean_damping.abs().max() > 1e-6


def test_committed_ambient_run_judges_next_era_against_next_mstd_as_the_readme_says():
    """results/ambient: the claims are judged on NExT-ERA - NExT-MSTD (no other pair's rows), and
    their verdicts at the headline 10 dB are those the README reports."""
    from bench.claims import judge, verdicts

    d = ROOT / "results" / "ambient"
    manifest = json.loads((d / "manifest.json").read_text())
    summary = pd.read_csv(d / "summary.csv")
    differences = pd.read_csv(d / "differences.csv")
    assert set(differences.reference) == {"next-mstd"}
    fresh = judge(manifest["config"], summary, differences, pd.read_csv(d / "trends.csv"))
    v = verdicts(fresh, 10.0, ("next-era", "next-mstd")).set_index("claim")
    assert list(v.verdict) == ["fails", "fails", "fails", "holds", "n/a"]
    assert v.text["C1"].startswith("NExT-ERA - NExT-MSTD mean damping")
    # the README's first example: C1 fails on mode 1 at c = 50 (L = 101)
    c1 = fresh[(fresh.claim == "C1") & (fresh.snr_db == 10.0) & (fresh["mode"] == 1)
               & (fresh.part == "positive for every c")].iloc[0]
    assert c1.verdict == "fails" and "c=50" in c1.statistic
    assert f"{c1.estimate:.3g}" == "-1.13e-06" and f"{c1.ci_low:.3g}" == "-1.43e-06"
