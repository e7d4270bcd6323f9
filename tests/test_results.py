"""The committed results are what the current code and configs produce: same study hash, finished,
and tables consistent with their own manifest (regenerate with the project's commands otherwise)."""

import json

import pandas as pd
import pytest

from bench.config import load_config

from .helpers import ROOT

RUNS = {"fig1": "fig1", "fig1-hz": "fig1-hz", "fig1-10k": "fig1-10k", "methods": "methods",
        "mimo": "mimo", "baselines/smoke": "smoke"}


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
