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
    assert cfg.estimate.methods == tuple(METHODS)


def test_a_tiny_ambient_study_through_the_commands(tmp_path):
    doc = ambient_doc(columns=[10, 20], realisations=3, snr_db=[10.0])
    cfg_file = write(tmp_path, doc)
    out = tmp_path / "run"
    res = invoke("run", cfg_file, "--out", out, "--quiet")
    assert res.exit_code == 0, res.output
    summary = pd.read_csv(out / "summary.csv")
    assert sorted(summary.method.unique()) == sorted(METHODS)
    diffs = pd.read_csv(out / "differences.csv")
    assert set(diffs.reference) == {"next-mstd"} and "next-era" in set(diffs.method)
    # verify: the Note's claims are not judged on ambient records, said in one line, exit 2
    res = invoke("verify", out)
    assert res.exit_code == 2 and "ambient" in res.output and "n/a" in res.output, res.output
    res = invoke("plot", out)
    assert res.exit_code == 0 and (out / "fig1.png").is_file(), res.output
    other = tmp_path / "again"
    assert invoke("run", cfg_file, "--out", other, "--quiet", "--jobs", "1").exit_code == 0
    res = invoke("compare", out, other)
    assert res.exit_code == 0 and "passed" in res.output, res.output
    pd.testing.assert_frame_equal(pd.read_csv(other / "summary.csv"), summary)


def test_the_suite_runs_the_estimators_of_its_scenarios_families():
    # the shipped suite is of impulse responses: the ambient built-ins would add only
    # not-applicable rows to its leaderboard; an ambient scenario brings them in
    from bench.suite import contenders, for_scenarios, scenario_docs

    docs = scenario_docs(shipped("suite/note.toml").parent)
    every, _ = contenders()
    chosen = [m.name for m in for_scenarios(every, docs.values())]
    assert [m.name for m in every if m.excitations == ("ambient",) and m.builtin] == \
        ["next-era", "next-mstd", "ssi-cov", "ssi-dat"]
    assert chosen == [m.name for m in every if "impulse" in m.excitations]
    ambient = {"signal": {"excitation": "ambient"}}
    assert [m.name for m in for_scenarios(every, [*docs.values(), ambient])] == \
        [m.name for m in every]
