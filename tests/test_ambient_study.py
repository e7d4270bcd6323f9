"""Ambient studies end to end: config, records, estimators, tables and the commands."""

import dataclasses

import numpy as np
import pandas as pd
import pytest

from bench.config import ConfigError, load_config, parse_config
from bench.crb_ambient import ambient_crb
from bench.kernels.ambient import estimate_ambient
from bench.kernels.statespace import simulate
from bench.pairing import paired_modes
from bench.shipped import shipped
from bench.sweep import records, run_sweep

from .helpers import invoke, study_doc, write

METHODS = ["next-era", "next-mstd", "ssi-cov", "ssi-dat"]


def ambient_doc(**sweep) -> dict:
    """A small valid ambient study: two well-damped modes, 600 samples (the exact bound's
    range, where it costs least)."""
    doc = {
        "name": "amb",
        "signal": {"excitation": "ambient", "samples": 600, "dt": 0.2,
                   "modes": [{"frequency": 1.0, "damping": 0.05},
                             {"frequency": 2.0, "damping": 0.05}]},
        "sweep": {"columns": [10, 20], "snr_db": [20.0, 5.0], "realisations": 4, "seed": 3},
        "estimate": {"methods": METHODS, "order": 4},
        "run": {"jobs": 1, "chunk": 2},
    }
    doc["sweep"].update(sweep)
    return doc


@pytest.fixture(scope="module")
def study():
    cfg = parse_config(ambient_doc())
    return cfg, run_sweep(cfg, jobs=1)


def test_records_are_the_kernels_simulation_from_the_documented_streams():
    cfg = parse_config(ambient_doc())
    sig, model = cfg.signal, cfg.signal.modal_model()
    y = records(cfg, 1, 3)  # (snr, 2, N, 1)
    var = cfg.noise_sigma() ** 2  # (snr, 1)
    for j, k in enumerate((1, 2)):
        a = np.random.default_rng([3, k, 1]).standard_normal((sig.samples, 4))
        b = np.random.default_rng([3, k]).standard_normal((sig.samples, 1))
        for s in range(2):
            np.testing.assert_allclose(y[s, j], simulate(model, a, b, var[s]), rtol=1e-12,
                                       atol=1e-12 * np.abs(y).max())
    # a realisation's record depends on (seed, k) only, not on the block it is drawn in
    np.testing.assert_array_equal(records(cfg, 0, 3)[:, 2], y[:, 1])
    # the SNR is the stationary variance over the noise variance, per channel
    power = np.einsum("on,nm,om->o", *(lambda d: (d.c, d.p, d.c))(
        __import__("bench.kernels.statespace", fromlist=["discrete"]).discrete(model)))
    np.testing.assert_allclose(var[:, 0], power[0] / 10 ** (np.array([20.0, 5.0]) / 10))


def test_sweep_equals_the_kernels_on_the_same_records(study):
    cfg, res = study
    sig, est = cfg.signal, cfg.estimate
    for ci, c in enumerate(cfg.sweep.columns):
        y = records(cfg, 0, 4)
        got = estimate_ambient(y.reshape(-1, sig.samples, 1), c, 4, METHODS)
        for mi, m in enumerate(METHODS):
            f, d, _ = paired_modes(got[m].poles, sig.dt, sig.true_poles, est.pairing)
            np.testing.assert_array_equal(res.damping[mi, :, ci], d.reshape(2, 4, 2))
            np.testing.assert_array_equal(res.frequency_hz[mi, :, ci], f.reshape(2, 4, 2))
    # one output: NExT-MSTD and SSI-cov are the same shift of the same column space
    np.testing.assert_allclose(res.damping[1], res.damping[2], rtol=1e-9, atol=1e-12)


def test_results_independent_of_chunk_size_and_jobs(study):
    cfg, ref = study
    for chunk, jobs in [(1, 1), (3, 2)]:
        other = dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, chunk=chunk))
        got = run_sweep(other, jobs=jobs)
        np.testing.assert_array_equal(got.damping, ref.damping)
        np.testing.assert_array_equal(got.frequency_hz, ref.frequency_hz)


def test_summary_bound_is_the_ambient_exact_bound(study):
    from bench.stats import summary_table

    cfg, res = study
    table = summary_table(cfg, res)
    model, var = cfg.signal.modal_model(), cfg.noise_sigma() ** 2
    for s, snr in enumerate(cfg.sweep.snr_db):
        b = ambient_crb(model, var[s], cfg.signal.samples)
        rows = table[(table.snr_db == snr) & (table.method == "next-era") & (table["columns"] == 10)]
        np.testing.assert_array_equal(rows.crb_damping, b.damping)
        np.testing.assert_array_equal(rows.crb_frequency_hz, b.frequency_hz)


def test_noise_free_estimates_converge_to_the_truth_as_the_record_grows():
    """No measurement noise (200 dB): the error is the record's finite length alone, and falls
    about as 1 / sqrt(N) (32 times the samples: 0.18 of the RMS error; asserted < 1/2)."""
    rms = {}
    for n in (1500, 48000):
        doc = ambient_doc(columns=[20], snr_db=[200.0], realisations=6)
        doc["signal"]["samples"] = n
        cfg = parse_config(doc)
        res = run_sweep(cfg, jobs=1)
        err = res.damping - cfg.signal.damping
        rms[n] = np.sqrt(np.nanmean(err**2, axis=(1, 2, 3)))  # per method
    assert np.all(rms[48000] < 0.5 * rms[1500]), rms
    assert np.all(rms[48000] < 0.01)  # for damping 0.05


def test_several_outputs_with_references():
    doc = ambient_doc(columns=[8], realisations=2)
    doc["signal"].update(outputs=2, inputs=2, intensity=[1.0, 0.5])
    doc["signal"]["modes"][0].update(shape=[1.0, 0.6], participation=[1.0, 0.2])
    doc["signal"]["modes"][1].update(shape=[0.7, -1.0], participation=[0.3, 1.0])
    doc["estimate"]["references"] = [2]
    cfg = parse_config(doc)
    assert cfg.estimate.references == (1,) and records(cfg, 0, 1).shape == (2, 1, 600, 2)
    assert parse_config(cfg.to_dict()).study_hash() == cfg.study_hash()  # round trip
    res = run_sweep(cfg, jobs=1)
    y = records(cfg, 0, 2).reshape(-1, 600, 2)
    got = estimate_ambient(y, 8, 4, METHODS, references=(1,))
    f, d, _ = paired_modes(got["ssi-dat"].poles, 0.2, cfg.signal.true_poles, "gated")
    np.testing.assert_array_equal(res.damping[3, :, 0], d.reshape(2, 2, 2))


BAD = [
    ("signal.excitation", "wind", "signal.excitation", "must be one of"),
    ("signal.modes.0.amplitude", 1.0, "signal.modes.1.amplitude", "impulse"),
    ("signal.modes.0.damping", 0.0, "signal.modes.1.damping", "stationary"),
    ("signal.intensity", [-1.0, 1.0], "signal.intensity", "list of 1"),
    ("signal.intensity", [-1.0], "signal.intensity[0]", ">= 0"),
    ("signal.intensity", [0.0], "signal.intensity", "all zero"),
    ("signal.modes.0.participation", [0.0], "signal.modes.1.participation", "all zero"),
    ("estimate.references", [2], "estimate.references[0]", "1 .. 1"),
    ("estimate.references", [], "estimate.references", "non-empty"),
    ("estimate.lags", 5000, "estimate.lags", "samples - 1"),
    ("estimate.lags", 15, "sweep.columns", "block rows"),
    ("estimate.algorithm", "loop", "estimate.algorithm", "ambient"),
    ("estimate.methods", ["era"], "estimate.methods[0]", "impulse records"),
    ("sweep.columns", [700], "sweep.columns", "lags"),
    ("noise", {"kind": "ar1", "phi": 0.5}, "noise.kind", "white"),
    ("noise", {"snr_samples": 100}, "noise.snr_samples", "impulse records only"),
]


@pytest.mark.parametrize("path,value,field,rule", BAD, ids=[b[0] + "=" + repr(b[1]) for b in BAD])
def test_a_bad_ambient_field_is_one_message_naming_it(path, value, field, rule):
    doc = ambient_doc()
    d, keys = doc, path.split(".")
    for k in keys[:-1]:
        d = d[int(k)] if isinstance(d, list) else d.setdefault(k, {})
    d[keys[-1]] = value
    with pytest.raises(ConfigError) as exc:
        parse_config(doc)
    assert exc.value.field == field and rule in str(exc.value), str(exc.value)


def test_the_families_fields_and_methods_do_not_mix():
    for path, value, field in (("signal.intensity", [1.0], "signal.intensity"),
                               ("estimate.lags", 9, "estimate.lags"),
                               ("estimate.methods", ["era", "ssi-cov"], "estimate.methods[1]")):
        doc = study_doc()
        section, key = path.split(".")
        doc[section][key] = value
        with pytest.raises(ConfigError) as exc:
            parse_config(doc)
        assert exc.value.field == field, str(exc.value)
    # an impulse study's resolved config has no ambient field: its hash cannot move
    assert "excitation" not in parse_config(study_doc()).to_dict()["signal"]


PLUGIN = '''
import numpy as np
from bench.kernels.ambient import estimate_ambient

def est(y, *, columns, order, dt, lags, references):
    assert y.ndim == 3 and lags == 2 * columns + 1 and references is None
    return estimate_ambient(y, columns, order, ["next-era"], references, lags)["next-era"].poles
est.excitation = "ambient"

def impulse_only(y, *, columns, order, dt):
    return np.zeros((y.shape[0], order), complex)

def bad(y, *, columns, order, dt):
    return None
bad.excitation = "wind"
'''


def test_a_plugin_declares_its_excitation(tmp_path):
    (tmp_path / "p.py").write_text(PLUGIN)
    doc = ambient_doc(columns=[10], realisations=2)
    doc["estimate"] = {"methods": ["next-era", "mine"], "order": 4,
                       "plugins": {"mine": "p.py:est"}}
    cfg = load_config(write(tmp_path, doc))
    res = run_sweep(cfg, jobs=1)
    np.testing.assert_array_equal(res.damping[0], res.damping[1])  # the same kernel
    for spec, rule in (("p.py:impulse_only", "takes impulse records"),
                       ("p.py:bad", "excitation = 'wind'")):
        doc["estimate"]["plugins"]["mine"] = spec
        with pytest.raises(ConfigError) as exc:
            load_config(write(tmp_path, doc))
        assert rule in str(exc.value), str(exc.value)


def test_shipped_ambient_config_loads():
    cfg = load_config(shipped("ambient"))
    assert cfg.signal.is_ambient and cfg.estimate.reference == "next-mstd"
    assert cfg.estimate.methods == ("next-era", "next-mstd", "ssi-dat")
    assert cfg.sweep.snr_db[:2] == (10.0, 5.0)  # the headline and C3's 5 dB


def test_a_tiny_ambient_study_through_the_commands(tmp_path, no_figures):
    doc = ambient_doc(columns=[10, 20], realisations=4, snr_db=[20.0])
    cfg_file = write(tmp_path, doc)
    out = tmp_path / "run"
    res = invoke("run", cfg_file, "--out", out, "--quiet")
    assert res.exit_code == 0, res.output
    summary = pd.read_csv(out / "summary.csv")
    assert sorted(summary.method.unique()) == sorted(METHODS)
    diffs = pd.read_csv(out / "differences.csv")
    assert set(diffs.reference) == {"next-mstd"} and "next-era" in set(diffs.method)
    # the run judged the Note's claims on NExT-ERA - NExT-MSTD, and verify writes the same
    written = (out / "claims.csv").read_bytes()
    res = invoke("verify", out)
    assert res.exit_code == 0 and "NExT-ERA - NExT-MSTD mean damping" in res.output, res.output
    assert (out / "claims.csv").read_bytes() == written
    claims = pd.read_csv(out / "claims.csv", keep_default_na=False, na_values=[""])
    # C1's first part by hand: the Bonferroni lower bounds of next-era - next-mstd over the two
    # column counts, t(1 - 0.025 / 2, n - 1), the lowest of them
    from scipy import stats

    for mode in (1, 2):
        d = diffs[(diffs.method == "next-era") & (diffs["mode"] == mode)]
        assert list(d.reference) == ["next-mstd"] * 2
        k = stats.t.ppf(1 - 0.025 / 2, d.paired.to_numpy() - 1)
        lo = d.diff_mean_damping.to_numpy() - k * d.diff_mean_damping_se.to_numpy()
        hi = d.diff_mean_damping.to_numpy() + k * d.diff_mean_damping_se.to_numpy()
        row = claims[(claims.claim == "C1") & (claims["mode"] == mode)
                     & (claims.part == "positive for every c")].iloc[0]
        if np.isnan(lo).any():  # fewer than 2 paired realisations at a column count
            assert row.verdict == "undecided" and "no interval" in row.statistic
            continue
        worst = int(np.argmin(lo))
        assert row.ci_low == pytest.approx(lo[worst], rel=1e-12)
        assert row.estimate == d.diff_mean_damping.iloc[worst]
        assert row.verdict == ("holds" if (lo > 0).all() else "fails" if (hi < 0).any()
                               else "undecided")
        # C2's centre is L / 2 = c + 1/2 with the default lags: both column counts are below it
        c2 = claims[(claims.claim == "C2") & (claims["mode"] == mode)
                    & (claims.part == "positive for c < centre")].iloc[0]
        assert "2 column counts" in c2.statistic
        # C4's denominator is the pair's own RMS errors, not SSI-dat's
        rms = summary[(summary["mode"] == mode) & summary.method.isin(["next-era", "next-mstd"])
                      ].groupby("columns").rms_damping.min()
        ratio = (d.set_index("columns").diff_mean_damping.abs() / rms).max()
        c4 = claims[(claims.claim == "C4") & (claims["mode"] == mode)
                    & claims.part.str.startswith("|diff_mean_damping|")].iloc[0]
        assert c4.estimate == pytest.approx(ratio, rel=1e-12)
    # a run without the pair's reference is refused naming the pair, one message, exit 2
    doc2 = ambient_doc(columns=[10], realisations=2, snr_db=[10.0])
    doc2["estimate"]["reference"] = "ssi-dat"
    other = tmp_path / "ssi"
    assert invoke("run", write(tmp_path, doc2, "ssi.toml"), "--out", other, "--quiet").exit_code == 0
    assert not (other / "claims.csv").exists()
    res = invoke("verify", other)
    assert res.exit_code == 2 and "next-era - next-mstd (ambient records)" in res.output
    assert "reference = 'next-mstd'" in res.output and "Traceback" not in res.output
    res = invoke("plot", out)
    assert res.exit_code == 0 and (out / "fig1.png").is_file(), res.output
    other = tmp_path / "again"
    assert invoke("run", cfg_file, "--out", other, "--quiet", "--jobs", "1").exit_code == 0
    res = invoke("compare", out, other)
    assert res.exit_code == 0 and "passed" in res.output, res.output
    pd.testing.assert_frame_equal(pd.read_csv(other / "summary.csv"), summary)


def test_the_suite_runs_the_estimators_of_its_scenarios_families():
    # a suite of impulse responses only would gain only not-applicable rows from the ambient
    # built-ins; the shipped suite has scenarios of both families, so it runs every estimator
    from bench.suite import contenders, for_scenarios, scenario_docs

    docs = scenario_docs(shipped("suite/note.toml").parent)
    every, _ = contenders()
    assert [m.name for m in every if m.excitations == ("ambient",) and m.builtin] == \
        ["next-era", "next-mstd", "ssi-cov", "ssi-dat"]
    impulse = [d for d in docs.values() if d["signal"].get("excitation") != "ambient"]
    assert len(impulse) == 9 and len(docs) == 15
    assert [m.name for m in for_scenarios(every, impulse)] == \
        [m.name for m in every if "impulse" in m.excitations]
    assert [m.name for m in for_scenarios(every, docs.values())] == [m.name for m in every]


def test_the_shear_frame_scenario_is_a_three_storey_shear_frame():
    """configs/suite/ambient-shear-frame.toml: the modes of M = I, K = [[2, -1, 0], [-1, 2, -1],
    [0, -1, 1]] (uniform storeys, floor 1 at the bottom), scaled to a first mode at 1 Hz, with
    mass-normalised shapes (top floor positive), a white force at each floor (participation =
    shape), and the closed forms its comment states, to the 6 or 7 digits written."""
    from scipy.linalg import eigh

    cfg = load_config(shipped("suite/ambient-shear-frame"))
    sig = cfg.signal
    assert (sig.outputs, sig.inputs, sig.frequency_unit) == (3, 3, "Hz")
    w2, phi = eigh(np.array([[2.0, -1, 0], [-1, 2, -1], [0, -1, 1]]))
    f = np.sqrt(w2 / w2[0])  # Hz, the first mode at 1 Hz
    np.testing.assert_allclose([m.frequency for m in sig.modes], f, rtol=1e-6)
    j, i = np.meshgrid(np.arange(1, 4), np.arange(1, 4))
    closed = 2 / np.sqrt(7) * np.sin((2 * j - 1) * i * np.pi / 7)  # floors x modes
    np.testing.assert_allclose(np.abs(closed), np.abs(phi), atol=1e-12)
    np.testing.assert_allclose(f, np.sin((2 * np.arange(1, 4) - 1) * np.pi / 14)
                               / np.sin(np.pi / 14), rtol=1e-12)
    for k, m in enumerate(sig.modes):
        want = phi[:, k] * np.sign(phi[2, k])
        np.testing.assert_allclose(m.shape, want, atol=1e-6)
        assert m.participation == m.shape and m.damping == 0.02
    assert sig.intensity == (1.0, 1.0, 1.0)


def test_an_ambient_scenario_of_the_suite_is_its_config_run_directly(tmp_path, monkeypatch,
                                                                     no_figures):
    """The suite runs ambient-note as `mstd-bench run` runs its config with the same estimators
    (the same tables, byte for byte), and its leaderboard rows are that run's: excitation
    ambient; the impulse scenarios, which no estimator chosen takes, are not run and list them
    as not applicable for want of an impulse form. Both sides call the same bound, shortened
    here to 200 samples (the exact form, fast); the heatmap is not drawn."""
    import tomllib

    import bench.plotting
    import bench.stats
    from bench.suite import NO_FORM

    real = bench.stats.ambient_crb
    monkeypatch.setattr(bench.stats, "ambient_crb", lambda m, v, n: real(m, v, min(n, 200)))
    monkeypatch.setattr(bench.plotting, "save", lambda fig, stem, *a, **k: [])
    out = tmp_path / "su"
    res = invoke("suite", "--methods", "next-era,next-mstd", "--realisations", "2",
                 "--jobs", "1", "--out", out)
    assert res.exit_code == 0, res.output
    assert "impulse records" not in res.output  # no estimator of impulse records to rank
    assert "ambient records: median RMS / sqrt(CRB)" in res.output
    doc = tomllib.loads(shipped("suite/ambient-note").read_text())
    doc["estimate"]["methods"] = ["next-era", "next-mstd"]
    doc["sweep"]["realisations"] = 2
    direct = tmp_path / "direct"
    res = invoke("run", write(tmp_path, doc), "--out", direct, "--quiet", "--jobs", "1")
    assert res.exit_code == 0, res.output
    for name in ("summary.csv", "differences.csv", "claims.csv"):
        assert (out / "ambient-note" / name).read_bytes() == (direct / name).read_bytes(), name
    board = pd.read_csv(out / "leaderboard.csv")
    rows = board[board.scenario == "ambient-note"].set_index("method")
    assert set(rows.excitation) == {"ambient"}
    assert list(rows.index) == ["next-era"] * 2 + ["next-mstd"] * 2
    summary = pd.read_csv(direct / "summary.csv")
    mine = rows.loc[["next-era", "next-mstd"]].reset_index()
    np.testing.assert_array_equal(mine.rms_over_crb.where(mine.status == "ok"),
                                  summary.efficiency_damping.where(mine.status == "ok"))
    impulse = board[board.excitation == "impulse"]
    assert impulse.scenario.nunique() == 9
    assert set(impulse.status) == {NO_FORM["impulse"]} == {"not applicable: no impulse form"}
    assert not (out / "note").exists()


def test_methods_lists_the_records_each_estimator_takes(tmp_path):
    import json

    from bench.methods import BUILTINS, builtin

    (tmp_path / "p.py").write_text(PLUGIN + "\nboth = est\nboth.excitation = ('impulse', "
                                   "'ambient')\n")
    doc = ambient_doc(columns=[10], realisations=2)
    doc["estimate"] = {"methods": ["next-era", "mine"], "order": 4,
                       "plugins": {"mine": "p.py:both"}}
    cfg = write(tmp_path, doc)
    res = invoke("methods", "--config", cfg)
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    assert lines[0].split() == ["name", "kind", "records", "MIMO", "source"]
    rows = {line.split()[0]: line.split()[1:4] for line in lines[1:]}
    for name in BUILTINS:
        m = builtin(name)
        want = "ambient" if name.startswith(("next-", "ssi-")) else "impulse"
        assert m.excitations == (want,)
        mimo = "n/a" if want == "ambient" else "yes" if name in ("era", "mstd") else "no"
        assert rows[name] == ["built-in", want, mimo], (name, rows[name])
    assert rows["mine"] == ["plugin", "impulse,ambient", "no"]
    res = invoke("methods", "--config", cfg, "--format", "json")
    assert res.exit_code == 0, res.output
    listed = {e["name"]: e for e in json.loads(res.output)}
    assert listed["next-era"]["records"] == ["ambient"] and listed["era"]["mimo"] is True
    assert listed["mine"]["records"] == ["impulse", "ambient"]
    assert listed["mine"]["status"] == "available" and listed["mine"]["kind"] == "plugin"
    assert list(listed) == [line.split()[0] for line in lines[1:]]  # the same rows, in order
    res = invoke("methods", "--format", "xml")
    assert res.exit_code == 2 and "--format" in res.output and "xml" in res.output
