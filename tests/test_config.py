import copy
from pathlib import Path

import pytest
from conftest import study_doc

from bench.config import ConfigError, load_config, parse_config

ROOT = Path(__file__).resolve().parents[1]


def test_shipped_fig1_config_is_the_notes_study():
    cfg = load_config(ROOT / "configs" / "fig1.toml")
    assert cfg.sweep.columns == tuple(range(60, 141, 2)) and len(cfg.sweep.columns) == 41
    assert cfg.sweep.snr_db == (10.0, 5.0, 20.0)
    assert cfg.sweep.realisations == 100 and cfg.estimate.order == 4
    assert cfg.signal.frequency_unit == "rad/s" and cfg.signal.samples == 200
    hz = load_config(ROOT / "configs" / "fig1-hz.toml")
    assert hz.signal.frequency_unit == "Hz" and hz.study_hash() != cfg.study_hash()


@pytest.mark.parametrize("name", ["fig1", "fig1-hz", "smoke"])
def test_shipped_configs_load(name):
    assert load_config(ROOT / "configs" / f"{name}.toml").name == name


def test_order_defaults_to_twice_the_modes():
    doc = study_doc()
    del doc["estimate"]["order"]
    assert parse_config(doc).estimate.order == 4


def test_run_settings_do_not_change_the_hash():
    a, b = study_doc(), study_doc()
    b["run"] = {"jobs": 2, "chunk": 99}
    assert parse_config(a).study_hash() == parse_config(b).study_hash()
    c = study_doc(seed=8)
    assert parse_config(c).study_hash() != parse_config(a).study_hash()


def _set(doc, path, value):
    d = doc
    keys = path.split(".")
    for k in keys[:-1]:
        d = d[int(k)] if isinstance(d, list) else d[k]
    if value is _DELETE:
        del d[keys[-1]]
    else:
        d[keys[-1]] = value


_DELETE = object()

BAD = [
    ("signal.samples", 0, "signal.samples", ">= 4"),
    ("signal.samples", 200.5, "signal.samples", "integer"),
    ("signal.dt", -0.1, "signal.dt", "> 0"),
    ("signal.dt", "fast", "signal.dt", "number"),
    ("signal.frequency_unit", "rpm", "signal.frequency_unit", "rad/s"),
    ("signal.modes", [], "signal.modes", "non-empty"),
    ("signal.modes.0.damping", 1.0, "signal.modes[0].damping", "0 <= damping < 1"),
    ("signal.modes.0.damping", -0.1, "signal.modes[0].damping", "0 <= damping < 1"),
    ("signal.modes.0.amplitude", 0.0, "signal.modes[0].amplitude", "non-zero"),
    ("signal.modes.1.frequency", 16.0, "signal.modes[1].frequency", "Nyquist"),
    ("signal.modes.0.freq", 1.0, "signal.modes[0].freq", "did you mean 'frequency'"),
    ("sweep.columns", [60, 60], "sweep.columns", "duplicate"),
    ("sweep.columns", [197], "sweep.columns", "order=4"),
    ("sweep.columns", {"start": 60, "stop": 50}, "sweep.columns.stop", ">= start"),
    ("sweep.snr_db", [10.0, 10.0], "sweep.snr_db", "duplicate"),
    ("sweep.snr_db", [float("nan")], "sweep.snr_db[0]", "finite"),
    ("sweep.snr_db", ["loud"], "sweep.snr_db[0]", "number"),
    ("sweep.snr_db", [1e6], "sweep.snr_db[0]", "-100 .. 200 dB"),
    ("sweep.realisations", 0, "sweep.realisations", ">= 1"),
    ("sweep.realisations", True, "sweep.realisations", "integer"),
    ("sweep.realisations", 10**9, "sweep.realisations", "GiB of memory"),
    ("sweep.seed", -1, "sweep.seed", ">= 0"),
    ("sweep.realisation", 5, "sweep.realisation", "did you mean 'realisations'"),
    ("estimate.methods", ["era", "esprit"], "estimate.methods[1]", "unknown method"),
    ("estimate.methods", ["era", "era"], "estimate.methods", "duplicate"),
    ("estimate.order", 3, "estimate.order", "even"),
    ("estimate.reference", "ls", "estimate.reference", "one of estimate.methods"),
    ("estimate.algorithm", "gpu", "estimate.algorithm", "one of fast, svd, loop"),
    ("run.jobs", 0, "run.jobs", ">= 1"),
    ("name", "a/b", "name", "letters"),
    ("extra", 1, "extra", "unknown key"),
]


@pytest.mark.parametrize(("path", "value", "field", "rule"), BAD, ids=[b[0] + "=" + repr(b[1]) for b in BAD])
def test_bad_values_are_refused_naming_field_and_value(path, value, field, rule):
    doc = copy.deepcopy(study_doc())
    _set(doc, path, value)
    with pytest.raises(ConfigError) as info:
        parse_config(doc, "x.toml")
    assert info.value.field == field
    msg = str(info.value)
    assert msg.startswith(f"x.toml: {field} = {_shown(value)!r}: ") and rule in msg


def _shown(value):
    """The offending value a message names: the element for a bad list item or range end."""
    if isinstance(value, list) and len(value) == 1 and not isinstance(value[0], dict):
        return value[0]
    if isinstance(value, list) and value and value[-1] == "esprit":
        return "esprit"
    if isinstance(value, dict):
        return value["stop"]
    return value


def test_missing_required_field():
    doc = study_doc()
    del doc["sweep"]["seed"]
    with pytest.raises(ConfigError, match=r"sweep\.seed = None: missing"):
        parse_config(doc)


def test_unreadable_and_invalid_toml(tmp_path):
    with pytest.raises(ConfigError, match="cannot be read"):
        load_config(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [unclosed\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(bad)


def test_overrides_are_validated(tmp_path):
    path = ROOT / "configs" / "smoke.toml"
    assert load_config(path, {"sweep.realisations": 3}).sweep.realisations == 3
    with pytest.raises(ConfigError, match=r"sweep\.realisations = 0"):
        load_config(path, {"sweep.realisations": 0})


def _mimo_doc():
    doc = study_doc()
    doc["signal"].update(outputs=2, inputs=2)
    for m in doc["signal"]["modes"]:
        m.update(shape=[1.0, 0.5], participation=[1.0, -0.5])
    return doc


def test_mimo_config_parses_and_keeps_siso_hashes_stable():
    cfg = parse_config(_mimo_doc())
    assert cfg.signal.is_mimo and cfg.signal.modes[0].shape == (1.0, 0.5)
    assert "outputs" not in parse_config(study_doc()).to_dict()["signal"]
    assert "shape" not in parse_config(study_doc()).to_dict()["signal"]["modes"][0]


@pytest.mark.parametrize(("path", "value", "field", "rule"), [
    ("signal.modes.0.shape", [1.0], "signal.modes[0].shape", "list of 2 numbers"),
    ("signal.modes.1.participation", [0.0, 0.0], "signal.modes[1].participation", "all zero"),
    ("estimate.methods", ["era", "kung"], "estimate.methods[1]", "MIMO studies support"),
])
def test_bad_mimo_values(path, value, field, rule):
    doc = _mimo_doc()
    _set(doc, path, value)
    with pytest.raises(ConfigError) as info:
        parse_config(doc)
    assert info.value.field == field and rule in str(info.value)


def test_shape_is_unknown_for_siso():
    doc = study_doc()
    doc["signal"]["modes"][0]["shape"] = [1.0]
    with pytest.raises(ConfigError, match="unknown key"):
        parse_config(doc)
