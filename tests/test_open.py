"""The open benchmark: the user's estimators (file, module, entry point), any scenario (swept
fields, column fractions, AR(1) noise) and the leaderboard, against oracles: the built-in ERA
re-implemented as a plugin, each point of a swept study run on its own, the noise contract's
prefix property and the bound with the full covariance."""

import copy
import json
import sys
import textwrap

import numpy as np
import pandas as pd
import pytest

from bench.config import ConfigError, parse_config
from bench.crb import crb, jacobian
from bench.noise import NoiseModel
from bench.stats import study_tables, summary_table
from bench.sweep import assemble, execute, plan, records, run_sweep

from .helpers import ROOT, invoke, study_doc, write

# ERA written out independently of bench.kernels: one full SVD per record
PLUGIN = textwrap.dedent('''
    import numpy as np

    def estimate(y, *, columns, order, dt):
        out = np.empty((len(y), order), complex)
        for k, row in enumerate(y):
            r = len(row) - columns
            h = np.array([[row[i + j] for j in range(columns + 1)] for i in range(r)])
            u, s, vt = np.linalg.svd(h[:, :-1])
            w = 1.0 / np.sqrt(s[:order])
            a = w[:, None] * (u[:, :order].T @ h[:, 1:] @ vt[:order].T) * w[None, :]
            out[k] = np.linalg.eigvals(a)
        return out
''')




@pytest.fixture
def plugins(tmp_path, monkeypatch):
    """The ERA re-implementation as a file, as a module on sys.path and as an entry point."""
    (tmp_path / "est").mkdir()
    (tmp_path / "est" / "fileera.py").write_text(PLUGIN)
    pkg = tmp_path / "site"
    (pkg / "labest").mkdir(parents=True)
    (pkg / "labest" / "__init__.py").write_text("")
    (pkg / "labest" / "pencil.py").write_text(PLUGIN)
    (pkg / "epmod.py").write_text(PLUGIN)
    info = pkg / "epdist-1.2.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: epdist\nVersion: 1.2\n")
    (info / "entry_points.txt").write_text("[mstd_bench.estimators]\nepera = epmod:estimate\n")
    monkeypatch.syspath_prepend(str(pkg))
    yield tmp_path
    for name in ("labest", "labest.pencil", "epmod"):
        sys.modules.pop(name, None)


def _plugin_doc(**sweep):
    doc = study_doc(**{"columns": [60, 100, 140], "snr_db": [10.0, 5.0], "realisations": 5,
                       **sweep})
    doc["estimate"] = {"methods": ["era", "mstd", "fileera", "pencil", "epera"], "order": 4,
                       "plugins": {"fileera": "est/fileera.py:estimate",
                                   "pencil": "labest.pencil:estimate"}}
    return doc


NUMERIC = ["mean_damping", "rms_damping", "mean_frequency_hz", "rms_frequency_hz", "std_damping",
           "se_mean_damping", "se_rms_damping", "crb_damping", "efficiency_damping", "failures"]


def test_plugins_reimplementing_era_reproduce_its_tables(plugins, no_figures):
    cfg = write(plugins, _plugin_doc())
    out = plugins / "run"
    res = invoke("run", cfg, "--out", out, "--quiet", "--jobs", "1")
    assert res.exit_code == 0, res.output
    summary = pd.read_csv(out / "summary.csv")
    era = summary[summary.method == "era"].reset_index(drop=True)
    for name in ("fileera", "pencil", "epera"):
        other = summary[summary.method == name].reset_index(drop=True)
        np.testing.assert_allclose(other[NUMERIC], era[NUMERIC], rtol=1e-12, atol=1e-15)
    diffs = pd.read_csv(out / "differences.csv")
    base = diffs[diffs.method == "era"].reset_index(drop=True)
    cols = [c for c in diffs if c.startswith("diff_")]
    for name in ("fileera", "pencil", "epera"):
        d = diffs[diffs.method == name].reset_index(drop=True)
        # differences of nearly equal estimates: 1e-12 relative to the estimates (~0.02, ~0.2 Hz)
        np.testing.assert_allclose(d[cols], base[cols], rtol=1e-12, atol=1e-13)
    manifest = json.loads((out / "manifest.json").read_text())
    kinds = {e["name"]: e for e in manifest["estimators"]}
    assert kinds["fileera"]["kind"] == "plugin" and kinds["fileera"]["sha256"]
    assert kinds["epera"]["kind"] == "entry point" and kinds["epera"]["version"] == "1.2"
    timing = pd.read_csv(out / "timing.csv").set_index("computation")
    assert set(timing.index) == {"era+mstd", "fileera", "pencil", "epera"}
    assert (timing.records == 3 * 2 * 5).all()  # columns x SNRs x realisations
    # every command works on the run
    assert invoke("verify", out).exit_code == 0
    res = invoke("compare", out, out, "--subset", "method=pencil,epera")
    assert res.exit_code == 0 and "largest |z| = 0.00" in res.output
    res = invoke("methods", "--config", cfg)
    assert res.exit_code == 0
    for name, kind in (("fileera", "plugin"), ("pencil", "plugin"), ("epera", "entry point")):
        assert any(line.split()[0] == name and f" {kind} " in line
                   for line in res.output.splitlines()), res.output


def test_editing_a_plugin_changes_the_study(plugins, no_figures):
    cfg = write(plugins, _plugin_doc(realisations=2))
    out = plugins / "run"
    assert invoke("run", cfg, "--out", out, "--quiet", "--jobs", "1").exit_code == 0
    path = plugins / "est" / "fileera.py"
    path.write_text(path.read_text() + "\n# tuned\n")
    res = invoke("run", cfg, "--out", out, "--quiet", "--jobs", "1")
    assert res.exit_code == 2 and "another study" in res.output
    assert invoke("run", cfg, "--out", out, "--quiet", "--jobs", "1", "--force").exit_code == 0


@pytest.mark.parametrize(("body", "needle"), [
    ("raise ValueError('bad batch')", "raised ValueError: bad batch (at fileera.py:"),
    ("return np.zeros((len(y) + 1, order), complex)", "returned poles of shape (9, 4) for 8"),
    ("return np.full((len(y), order), 'x')", "returned poles of dtype <U1"),
    ("return [[1, 2], [3]]", "not an array of poles"),
])
def test_a_broken_plugin_stops_the_run_with_one_message(plugins, body, needle):
    (plugins / "est" / "fileera.py").write_text(
        "import numpy as np\n\ndef estimate(y, *, columns, order, dt):\n    " + body + "\n")
    doc = _plugin_doc(realisations=5)
    doc["estimate"]["methods"] = ["era", "mstd", "fileera"]
    cfg = write(plugins, doc)
    out = plugins / "run"
    res = invoke("run", cfg, "--out", out, "--quiet", "--jobs", "1")
    assert res.exit_code == 1, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "estimator 'fileera'" in lines[0] and needle in lines[0], lines
    # units of 4 realisations at 2 SNRs, costliest (c = 100) first
    assert "(in work unit columns=100, realisations 0..3)" in lines[0]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "failed"


@pytest.mark.parametrize(("plugins_table", "needle"), [
    ({"fileera": "est/missing.py:estimate"}, "is not a file"),
    ({"fileera": "est/fileera.py:nothing"}, "has no attribute 'nothing'"),
    ({"fileera": "no_such_module_xyz:f"}, "cannot be imported: ModuleNotFoundError"),
    ({"fileera": "no-colon"}, "expected 'package.module:function'"),
    ({"fileera": 3}, "must be a string"),
    ({"era": "est/fileera.py:estimate"}, "is a built-in estimator"),
])
def test_a_plugin_that_cannot_be_used_is_a_config_error(plugins, plugins_table, needle):
    doc = _plugin_doc()
    doc["estimate"]["methods"] = ["era", "mstd", "fileera"]
    doc["estimate"]["plugins"] = plugins_table
    cfg = write(plugins, doc)
    res = invoke("run", cfg, "--out", plugins / "never")
    assert res.exit_code == 2 and needle in res.output, res.output
    assert res.output.startswith("mstd-bench: error: ") and "Traceback" not in res.output
    assert not (plugins / "never").exists()


def test_an_unknown_method_names_the_known_ones(tmp_path):
    doc = study_doc()
    doc["estimate"]["methods"] = ["era", "mstd", "esprit"]
    res = invoke("run", write(tmp_path, doc), "--out", tmp_path / "never")
    assert res.exit_code == 2 and "unknown method 'esprit'" in res.output
    assert "did you mean 'tls-esprit'" in res.output and "[estimate.plugins]" in res.output


# ------------------------------------------------------------------ any scenario

SWEPT = study_doc(columns={"fractions": [0.3, 0.5]}, snr_db=[10.0, 5.0], realisations=8,
                  axes={"samples": [100, 160], "modes.2.frequency": [1.1, 1.4],
                        "noise.phi": [0.0, 0.8]})
SWEPT["noise"] = {"kind": "ar1", "phi": 0.5}


def _point_doc(values):
    doc = copy.deepcopy(SWEPT)
    del doc["sweep"]["axes"]
    doc["signal"]["samples"] = values["samples"]
    doc["signal"]["modes"][1]["frequency"] = values["modes.2.frequency"]
    doc["noise"]["phi"] = values["noise.phi"]
    return doc


def test_a_swept_study_reproduces_its_points_run_one_by_one():
    cfg = parse_config(SWEPT)
    assert cfg.n_points == 8
    results = []
    execute(cfg, plan(cfg), 1, results.append)
    tables = study_tables(cfg, [assemble(cfg, results, p) for p in range(cfg.n_points)])
    keys = ["samples", "modes.2.frequency", "noise.phi"]
    assert list(tables["summary"].columns[:5]) == [*keys, "column_fraction", "snr_db"]
    for p in range(cfg.n_points):
        values = cfg.point_values(p)
        alone = parse_config(_point_doc(values))
        own = study_tables(alone, [run_sweep(alone, jobs=1)])
        for name, table in tables.items():
            sel = table.loc[(table[keys] == pd.Series(values)).all(axis=1)]
            sel = sel.drop(columns=[*keys, "column_fraction"], errors="ignore")
            expect = own[name].drop(columns=["column_fraction"], errors="ignore")
            pd.testing.assert_frame_equal(sel.reset_index(drop=True), expect, check_exact=True)
    # c = round(fraction * N) per point
    assert cfg.point(0).sweep.columns == (30, 50) and cfg.point(4).sweep.columns == (48, 80)


@pytest.mark.parametrize("noise", [NoiseModel(), NoiseModel("ar1", 0.8)])
def test_shorter_records_see_a_prefix_of_the_same_noise(noise):
    docs = []
    for n in (100, 200):
        doc = study_doc(columns=[40], snr_db=[10.0], realisations=3)
        doc["signal"]["samples"] = n
        if noise.kind == "ar1":
            doc["noise"] = {"kind": "ar1", "phi": noise.phi}
        docs.append(parse_config(doc))
    unit = []
    for cfg in docs:
        y = records(cfg, 0, 3)[0]
        unit.append((y - cfg.signal.clean()) / cfg.signal.noise_sigma(10.0))
    np.testing.assert_allclose(unit[1][:, :100], unit[0], rtol=0, atol=1e-12)
    w = np.random.default_rng([7, 2]).standard_normal(200)  # realisation 2 of seed 7
    np.testing.assert_allclose(unit[1][2], noise.colour(w), rtol=0, atol=1e-12)


def test_the_bound_in_the_tables_is_that_of_the_noise_model():
    cfg = parse_config(SWEPT)
    point = next(p for p in range(cfg.n_points) if cfg.point_values(p)["noise.phi"] == 0.8)
    results = []
    execute(cfg, [u for u in plan(cfg) if u.point == point], 1, results.append)
    alone = cfg.point(point)
    table = summary_table(alone, assemble(cfg, results, point))
    sig = alone.signal
    # oracle: the Fisher matrix with the full covariance sigma^2 phi^|i-j|
    j = jacobian(sig)
    sigma = float(sig.noise_sigma(10.0))
    lags = np.abs(np.subtract.outer(np.arange(sig.samples), np.arange(sig.samples)))
    inv = np.linalg.inv(j.T @ np.linalg.solve(sigma**2 * 0.8**lags, j))
    expect = []
    for i, (mode, w) in enumerate(zip(sig.modes, sig.omega, strict=True)):
        s, wd = mode.damping * w, w * np.sqrt(1 - mode.damping**2)
        g = np.array([wd**2 / w**3, -s * wd / w**3])
        blk = inv[np.ix_([4 * i + 2, 4 * i + 3], [4 * i + 2, 4 * i + 3])]
        expect.append(np.sqrt(g @ blk @ g))
    got = table[(table.snr_db == 10.0) & (table.method == "era")].groupby("mode").crb_damping.first()
    np.testing.assert_allclose(got.to_numpy(), expect, rtol=1e-10)
    assert (got.to_numpy() > 1.5 * crb(sig, sigma).damping).all()  # not the white bound


BAD_SCENARIOS = [
    ({"noise": {"kind": "pink"}}, "noise.kind", "must be one of white, ar1"),
    ({"noise": {"kind": "ar1", "phi": 1.0}}, "noise.phi", "|phi| < 1"),
    ({"noise": {"kind": "ar1"}}, "noise.phi", "needs phi"),
    ({"noise": {"phi": 0.5}}, "noise.phi", 'applies to kind = "ar1" only'),
    ({"noise": {"kind": "ar1", "phi": 0.5, "rho": 1}}, "noise.rho", "unknown key"),
    ({"axes": {"sample": [100]}}, "sweep.axes.sample", "did you mean 'samples'"),
    ({"axes": {"samples": []}}, "sweep.axes.samples", "non-empty list"),
    ({"axes": {"samples": [100, 100]}}, "sweep.axes.samples", "duplicate"),
    ({"axes": {"samples": ["many"]}}, "sweep.axes.samples[0]", "must be a number"),
    ({"axes": {"modes.3.frequency": [1.0]}}, "sweep.axes.modes.3.frequency", "has 2 mode(s)"),
    ({"axes": {"modes.2.frequency": [1.1, 40.0]}}, "signal.modes.2.frequency",
     "(at the combination modes.2.frequency=40.0 of sweep.axes)"),
    ({"axes": {"noise.phi": [0.5]}}, "noise.phi", 'applies to kind = "ar1" only'),
    ({"axes": {"samples": list(range(100, 200)), "dt": [0.1 + i / 1000 for i in range(101)]}},
     "sweep.axes", "more than 10,000 combinations"),
    ({"columns": {"fractions": [0.5, 1.2]}}, "sweep.columns.fractions[1]", "must be in (0, 1)"),
    ({"columns": {"fractions": [0.5, 0.501]}}, "sweep.columns.fractions", "round to the same"),
    ({"columns": {"fractions": [0.01]}}, "sweep.columns.fractions[0]", "gives c = round(0.01"),
    ({"columns": {"fractions": [0.5], "step": 2}}, "sweep.columns.step", "unknown key"),
]


@pytest.mark.parametrize(("change", "field", "rule"), BAD_SCENARIOS,
                         ids=[b[1] + ":" + b[2][:20] for b in BAD_SCENARIOS])
def test_every_new_field_is_validated(tmp_path, change, field, rule):
    doc = study_doc()
    if "noise" in change:
        doc["noise"] = change["noise"]
    if "axes" in change:
        doc["sweep"]["axes"] = change["axes"]
        doc["sweep"]["columns"] = {"fractions": [0.4]}
    if "columns" in change:
        doc["sweep"]["columns"] = change["columns"]
    with pytest.raises(ConfigError) as info:
        parse_config(doc, "x.toml")
    assert info.value.field == field and rule in str(info.value), str(info.value)
    res = invoke("run", write(tmp_path, doc), "--out", tmp_path / "never")
    assert res.exit_code == 2 and res.output.startswith("mstd-bench: error: ")
    assert not (tmp_path / "never").exists()


def test_a_swept_run_through_every_command(tmp_path, no_figures):
    doc = copy.deepcopy(SWEPT)
    doc["sweep"]["realisations"] = 4
    doc["sweep"]["axes"] = {"samples": [100, 160]}
    cfg = write(tmp_path, doc)
    out = tmp_path / "run"
    assert invoke("run", cfg, "--out", out, "--quiet").exit_code == 0
    res = invoke("plot", out, "--x", "samples")
    assert res.exit_code == 0 and "differences-vs-samples.png" in res.output
    assert (out / "efficiency-vs-samples.pdf").stat().st_size > 0
    res = invoke("plot", out, "--x", "dt")
    assert res.exit_code == 2
    assert "must be one of this run's keys: columns, snr_db, samples" in res.output
    res = invoke("verify", out)
    assert res.exit_code == 0 and res.output.count("n/a") >= 4 and "sweeps samples" in res.output
    res = invoke("compare", out, out, "--subset", "samples=100")
    assert res.exit_code == 0 and "compared 16 rows" in res.output


def test_plot_writes_pages_and_names_what_it_leaves_out(tmp_path, monkeypatch, no_figures):
    """Two pages of two rows each hold the figures of a 2-point study of two modes; with room for
    one page, plot says what it left out. The pages are laid out before any is drawn, so the
    limits are those of this process even where the pages are drawn in workers."""
    from bench import plotting

    doc = copy.deepcopy(SWEPT)
    doc["sweep"].update(realisations=3)
    doc["sweep"]["axes"] = {"samples": [100, 160]}
    out = tmp_path / "run"
    assert invoke("run", write(tmp_path, doc), "--out", out, "--quiet").exit_code == 0
    monkeypatch.setattr(plotting, "ROWS_PER_PAGE", 2)
    res = invoke("plot", out)
    assert res.exit_code == 0 and "warning" not in res.output
    written = {p.name for p in out.iterdir() if p.suffix in (".png", ".pdf")}
    assert written == {f"{s}.{e}" for s in ("fig1", "fig1-page2", "efficiency",
                                            "efficiency-page2") for e in ("png", "pdf")}
    manifest = json.loads((out / "manifest.json").read_text())
    assert written <= set(manifest["outputs"])  # recorded as the tool's own
    monkeypatch.setattr(plotting, "MAX_PAGES", 1)
    res = invoke("plot", out, "--x", "snr_db")  # the help's "any of its keys" includes the SNR
    assert res.exit_code == 0 and "differences-vs-snr_db.png" in res.output
    assert ("mstd-bench: warning: differences-vs-snr_db: at most 1 page of 2 panel rows are "
            "drawn; left out 6 of 8 panel rows (mode x samples x column_fraction), from 'mode = "
            "1, N = 100, c/N = 0.5' to 'mode = 2, N = 160, c/N = 0.5'") in res.output


# ------------------------------------------------------------------ the leaderboard


def test_the_suite_runs_every_kind_of_estimator(plugins, monkeypatch):

    monkeypatch.chdir(plugins)  # a file given on the command line is the current directory's
    out = plugins / "suite"
    res = invoke("suite", "--out", out, "--realisations", "3", "--quiet", "--methods",
                 "era,mstd,fileera,pencil,epera", "--plugin", "fileera=est/fileera.py:estimate",
                 "--plugin", "pencil=labest.pencil:estimate", "--jobs", "1")
    assert res.exit_code == 0, res.output
    board = pd.read_csv(out / "leaderboard.csv")
    from bench.suite import SCENARIOS

    assert list(dict.fromkeys(board.scenario)) == list(SCENARIOS)
    mimo = board[board.scenario == "mimo"].groupby("method").status.first()
    assert mimo["era"] == "ok"
    for name in ("fileera", "pencil", "epera"):
        assert mimo[name].startswith("not applicable")
        siso = board[(board.scenario != "mimo") & (board.excitation == "impulse")]
        mine = siso[siso.method == name].reset_index(drop=True)
        era = siso[siso.method == "era"].reset_index(drop=True)
        np.testing.assert_allclose(mine.rms_over_crb, era.rms_over_crb, rtol=1e-12)
        np.testing.assert_allclose(mine.bias_over_crb, era.bias_over_crb, rtol=1e-10, atol=1e-14)
        assert (mine.estimates_per_second > 0).all()
    assert (out / "leaderboard.png").stat().st_size > 0
    res = invoke("suite", "--out", plugins / "est")  # a directory of the user's
    assert res.exit_code == 2 and "other than a suite's" in res.output


def test_the_worked_example_plugin_reproduces_mstd(tmp_path):
    import tomllib

    root = ROOT / "examples"
    doc = tomllib.loads((root / "pencil.toml").read_text())
    doc["sweep"]["realisations"] = 6
    doc["estimate"]["plugins"]["pencil"] = str(root / "pencil.py") + ":estimate"
    cfg = parse_config(doc)
    summary = study_tables(cfg, [run_sweep(cfg, jobs=1)])["summary"]
    mstd = summary[summary.method == "mstd"].reset_index(drop=True)
    pencil = summary[summary.method == "pencil"].reset_index(drop=True)
    np.testing.assert_allclose(pencil[NUMERIC], mstd[NUMERIC], rtol=1e-12, atol=1e-15)


def test_the_heatmap_makes_good_look_good_and_tells_every_state_apart():
    """1 (efficient) is the best colour and a ratio below it is not better; bound uninformative,
    all failed, mostly misidentified and not applicable each have a colour of their own (an
    all-failure cell was the grey of not applicable), named in the cell and in the legend; a
    cell with a mode that never resolved has no value (a mean over the others would pass for
    the scenario's)."""
    from matplotlib.colors import to_rgba

    from bench.suite import heatmap

    cols = ["scenario", "method", "mode", "status", "rms_over_crb", "failure_rate",
            "misidentified_rate"]
    rows = [("s", "a", 1, "ok", 1.0, 0.0, 0.0), ("s", "a", 2, "ok", 1.0, 0.0, 0.0),
            ("t", "a", 1, "ok", 0.6, 0.0, 0.0), ("u", "a", 1, "ok", 4.0, 0.05, 0.2),
            ("s", "b", 1, "bound uninformative", np.nan, 0.1, 0.7),
            ("t", "b", 1, "all failed", np.nan, 1.0, 0.0),
            ("u", "b", 1, "ok", 2.0, 0.0, 0.0), ("u", "b", 2, "mostly misidentified", 3.0, 0.0,
                                                 0.9),
            ("s", "c", 0, "not applicable: no MIMO form", np.nan, np.nan, np.nan)]
    board = pd.DataFrame(rows, columns=cols)
    fig = heatmap(board)
    ax = fig.axes[0]
    texts = [t.get_text() for t in ax.texts]
    assert texts == ["1", "0.6", "4\n25% unres.", "bound\nuninformative\n80% unres.",
                     "all failed\n100% unres.", "mostly\nmisidentified\n90% unres.", "n/a"]
    rgba = ax.images[0].get_array()
    good = rgba[0, 0]
    np.testing.assert_array_equal(rgba[0, 1], good)  # below 1 is not better than 1
    states = [tuple(rgba[i, j]) for i, j in [(0, 0), (0, 2), (1, 0), (1, 1), (1, 2), (2, 0)]]
    assert len(set(states)) == 6  # ok (two ratios), uninformative, failed, misidentified, n/a
    assert tuple(rgba[2, 0]) == to_rgba("white") and tuple(rgba[1, 1]) != to_rgba("0.85")
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert legend == ["n/a", "bound uninformative", "all failed", "mostly misidentified"]
    # the worse ratio is darker: luminance falls from 1 to 4
    lum = rgba[..., :3] @ [0.2126, 0.7152, 0.0722]
    assert lum[0, 0] > lum[0, 2]


def test_leaderboard_rows_status_rates_and_integer_counts(tmp_path):
    """A suite of ERA and LS on 12 realisations: the statuses follow the rule (close modes and
    the short record uninformative, LS mostly misidentified), the rates add up, the ratios are
    empty where the bound is uninformative, and counts are written as integers."""
    out = tmp_path / "su"
    res = invoke("suite", "--methods", "era,ls", "--realisations", "12", "--out", out, "--quiet",
                 "--jobs", "1")
    assert res.exit_code == 0, res.output
    text = (out / "leaderboard.csv").read_text().splitlines()
    from bench.suite import COLUMNS

    assert text[0].split(",") == COLUMNS
    board = pd.read_csv(out / "leaderboard.csv")
    assert ",12," in text[1] and ",12.0," not in "\n".join(text)
    era = board[board.method == "era"].set_index(["scenario", "mode"])
    assert (era.loc[["close-modes", "short-record"]].status == "bound uninformative").all()
    assert era.loc[["close-modes", "short-record"]].rms_over_crb.isna().all()
    # the ambient scenarios are not run: neither estimator takes ambient records
    assert (era[era.excitation == "ambient"].status == "not applicable: no ambient form").all()
    impulse = era[era.excitation == "impulse"]
    assert (impulse[~impulse.index.get_level_values(0).isin(["close-modes", "short-record"])]
            .status == "ok").all()
    ls = board[(board.method == "ls") & (board.excitation == "impulse")
               & ~board.scenario.isin(["close-modes", "short-record", "mimo"])]
    assert (ls.status.isin(["mostly misidentified", "all failed"])).all()
    ran = board[~board.status.str.startswith("not applicable")]
    total = ran.failure_rate + ran.misidentified_rate + ran.resolution_rate
    np.testing.assert_allclose(total, 1.0, rtol=0, atol=1e-15)
    assert ((ran.resolution_rate_ci_low <= ran.resolution_rate)
            & (ran.resolution_rate <= ran.resolution_rate_ci_high)).all()
    for s in ("note", "close-modes"):
        summary = pd.read_csv(out / s / "summary.csv").set_index(["method", "mode"])
        mine = board[board.scenario == s].set_index(["method", "mode"])
        np.testing.assert_array_equal(mine.misidentified_rate * 12,
                                      summary.loc[mine.index].misidentified)


def test_a_suite_of_single_channel_estimators_lists_the_mimo_scenario_not_applicable(tmp_path):
    """No chosen estimator has a MIMO form: the MIMO scenario is not run (it crashed), and the
    leaderboard says not applicable for each, beside the scenarios that ran."""
    out = tmp_path / "su"
    res = invoke("suite", "--methods", "kung,ls", "--realisations", "2", "--out", out, "--quiet")
    assert res.exit_code == 0, res.output
    board = pd.read_csv(out / "leaderboard.csv")
    mimo = board[board.scenario == "mimo"]
    assert sorted(mimo.method) == ["kung", "ls"]
    assert (mimo.status == "not applicable: no MIMO form").all()
    assert (board[board.scenario != "mimo"].status != "not applicable: no MIMO form").all()
    impulse = board[board.excitation == "impulse"]
    assert impulse[impulse.scenario != "mimo"].scenario.nunique() == 8
    assert not (out / "mimo").exists()
    # nor are the ambient scenarios, whose records neither estimator takes
    ambient = board[board.excitation == "ambient"]
    assert ambient.scenario.nunique() == 6 and (ambient.status == "not applicable: no ambient "
                                                "form").all()
    assert not any((out / s).exists() for s in ambient.scenario)
    assert "mimo" in json.loads((out / "suite.json").read_text())["scenarios"]


@pytest.mark.parametrize(("methods", "needle"), [("", "names no method"),
                                                 ("era,era", "era named twice")])
def test_suite_methods_that_name_nothing_or_twice_are_refused(tmp_path, methods, needle):
    res = invoke("suite", "--methods", methods, "--out", tmp_path / "su")
    assert res.exit_code == 2 and needle in res.output and "--methods" in res.output
    assert not (tmp_path / "su").exists()


def test_the_suites_ranking_compares_the_estimators_on_the_same_cells():
    # "pencil" is not applicable to the MIMO scenario, where ERA's ratio is high: over each
    # method's own cells ERA would rank worse than the identical pencil (1.5 against 1.1)
    from bench.suite import ranking

    rows = [("note", "era", 1, "ok", 1.0), ("note", "era", 2, "ok", 1.2),
            ("note", "pencil", 1, "ok", 1.0), ("note", "pencil", 2, "ok", 1.2),
            ("mimo", "era", 1, "ok", 3.0), ("mimo", "era", 2, "ok", 3.0),
            ("mimo", "pencil", 0, "not applicable: no MIMO form", np.nan),
            ("close", "era", 1, "bound uninformative", np.nan),
            ("close", "pencil", 1, "bound uninformative", np.nan)]
    board = pd.DataFrame(rows, columns=["scenario", "method", "mode", "status", "rms_over_crb"])
    best, cells = ranking(board)
    assert cells == 2
    assert best.to_dict() == {"era": pytest.approx(1.1), "pencil": pytest.approx(1.1)}
    # on the MIMO record alone pencil scores no cell: it is not ranked (NaN, last), and does not
    # leave ERA without a cell
    best, cells = ranking(board[board.scenario == "mimo"])
    assert cells == 2 and list(best.index) == ["era", "pencil"]
    assert best["era"] == 3.0 and np.isnan(best["pencil"])


def test_an_estimator_that_scores_no_cell_does_not_empty_the_ranking():
    # as LS on the shipped suite: mostly misidentified everywhere; the others' common cells
    # stay those every estimator that scored any cell scored
    from bench.suite import ranking

    rows = [("note", "era", 1, "ok", 1.2), ("note", "ls", 1, "mostly misidentified", np.nan),
            ("sep", "era", 1, "ok", 1.0), ("sep", "ls", 1, "all failed", np.nan),
            ("sep", "kung", 1, "ok", 0.9), ("note", "kung", 1, "bound uninformative", np.nan)]
    board = pd.DataFrame(rows, columns=["scenario", "method", "mode", "status", "rms_over_crb"])
    best, cells = ranking(board)
    assert cells == 1 and best.drop("ls").to_dict() == {"kung": 0.9, "era": 1.0}
    assert list(best.index) == ["kung", "era", "ls"] and np.isnan(best["ls"])


def test_an_estimator_ok_on_few_cells_does_not_shrink_the_common_set():
    # as oma-python's windowed SSI on the ambient scenarios: ok on 1 of 4 cells; the others are
    # ranked over the 3 cells each scored, not over the one it scored
    from bench.suite import ranking

    rows = [(s, m, 1, "ok", v) for s, vals in (("a", (1.0, 2.0, 9.0)), ("b", (1.1, 1.4, None)),
                                               ("c", (1.3, 1.2, None)), ("d", (None, 1.0, None)))
            for m, v in zip(("x", "y", "win"), vals, strict=True) if v is not None]
    rows += [("b", "win", 1, "mostly misidentified", np.nan),
             ("c", "win", 1, "mostly misidentified", np.nan),
             ("d", "x", 1, "all failed", np.nan), ("d", "win", 1, "all failed", np.nan)]
    board = pd.DataFrame(rows, columns=["scenario", "method", "mode", "status", "rms_over_crb"])
    best, cells = ranking(board)
    assert cells == 3 and list(best.index) == ["x", "y", "win"] and np.isnan(best["win"])
    assert best.drop("win").to_dict() == {"x": 1.1, "y": 1.4}


def test_rankings_never_compare_the_families():
    """An estimator of ambient records is ranked with the other estimators of ambient records on
    the ambient scenarios' common cells, never against the impulse estimators (which share no
    cell with it); one that takes both families is ranked in each; the MIMO rule still holds."""
    from bench.suite import NO_FORM, rankings

    na_imp, na_amb, na_mimo = NO_FORM["impulse"], NO_FORM["ambient"], \
        "not applicable: no MIMO form"
    rows = [("note", "impulse", "era", 1, "ok", 1.2), ("note", "impulse", "both", 1, "ok", 1.1),
            ("note", "impulse", "next-era", 0, na_imp, np.nan),
            ("mimo", "impulse", "era", 1, "ok", 3.0), ("mimo", "impulse", "both", 0, na_mimo,
                                                       np.nan),
            ("mimo", "impulse", "next-era", 0, na_imp, np.nan),
            ("a-note", "ambient", "era", 0, na_amb, np.nan),
            ("a-note", "ambient", "both", 1, "ok", 1.6), ("a-note", "ambient", "next-era", 1,
                                                          "ok", 1.7),
            ("a-frame", "ambient", "era", 0, na_amb, np.nan),
            ("a-frame", "ambient", "both", 1, "ok", 1.0),
            ("a-frame", "ambient", "next-era", 1, "bound uninformative", np.nan)]
    board = pd.DataFrame(rows, columns=["scenario", "excitation", "method", "mode", "status",
                                        "rms_over_crb"])
    got = rankings(board)
    assert list(got) == ["impulse", "ambient"]
    best, cells = got["impulse"]
    assert cells == 1 and best.to_dict() == {"both": 1.1, "era": 1.2}
    best, cells = got["ambient"]
    assert cells == 1 and best.to_dict() == {"both": 1.6, "next-era": 1.7}
    # a leaderboard without the column (written before it existed) is of impulse records
    old = board[board.excitation == "impulse"].drop(columns="excitation")
    assert list(rankings(old)) == ["impulse"]
    assert rankings(old)["impulse"][0].to_dict() == {"both": 1.1, "era": 1.2}
