import copy
from pathlib import Path
from typing import NamedTuple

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
SAME = object()


class Bad(NamedTuple):
    """A bad config value and what the refusal must say about it."""

    path: str  # where to put it in the document
    value: object
    field: str  # the field the message names
    rule: str  # a phrase of the rule
    shown: object = SAME  # the value the message names, when not ``value`` itself


BAD = [
    Bad("signal.samples", 0, "signal.samples", ">= 4"),
    Bad("signal.samples", 200.5, "signal.samples", "integer"),
    Bad("signal.dt", -0.1, "signal.dt", "> 0"),
    Bad("signal.dt", "fast", "signal.dt", "number"),
    Bad("signal.frequency_unit", "rpm", "signal.frequency_unit", "rad/s"),
    Bad("signal.modes", [], "signal.modes", "non-empty"),
    Bad("signal.modes.0.damping", 1.0, "signal.modes[0].damping", "0 <= damping < 1"),
    Bad("signal.modes.0.damping", -0.1, "signal.modes[0].damping", "0 <= damping < 1"),
    Bad("signal.modes.0.amplitude", 0.0, "signal.modes[0].amplitude", "non-zero"),
    Bad("signal.modes.1.frequency", 16.0, "signal.modes[1].frequency", "Nyquist"),
    Bad("signal.modes.0.freq", 1.0, "signal.modes[0].freq", "did you mean 'frequency'"),
    Bad("sweep.columns", [60, 60], "sweep.columns", "duplicate"),
    Bad("sweep.columns", [197], "sweep.columns", "order=4", shown=197),
    Bad("sweep.columns", {"start": 60, "stop": 50}, "sweep.columns.stop", ">= start", shown=50),
    Bad("sweep.snr_db", [10.0, 10.0], "sweep.snr_db", "duplicate"),
    Bad("sweep.snr_db", [float("nan")], "sweep.snr_db[0]", "finite", shown=float("nan")),
    Bad("sweep.snr_db", ["loud"], "sweep.snr_db[0]", "number", shown="loud"),
    Bad("sweep.snr_db", [1e6], "sweep.snr_db[0]", "-100 .. 200 dB", shown=1e6),
    Bad("sweep.realisations", 0, "sweep.realisations", ">= 1"),
    Bad("sweep.realisations", True, "sweep.realisations", "integer"),
    Bad("sweep.realisations", 10**9, "sweep.realisations", "GiB of memory"),
    Bad("sweep.seed", -1, "sweep.seed", ">= 0"),
    Bad("sweep.realisation", 5, "sweep.realisation", "did you mean 'realisations'"),
    Bad("estimate.methods", ["era", "esprit"], "estimate.methods[1]", "unknown method", shown="esprit"),
    Bad("estimate.methods", ["era", "era"], "estimate.methods", "duplicate"),
    Bad("estimate.order", 3, "estimate.order", "even"),
    Bad("estimate.reference", "ls", "estimate.reference", "one of estimate.methods"),
    Bad("estimate.algorithm", "gpu", "estimate.algorithm", "one of fast, svd, loop"),
    Bad("run.jobs", 0, "run.jobs", ">= 1"),
    Bad("name", "a/b", "name", "letters"),
    Bad("extra", 1, "extra", "unknown key"),
    # the SNR is relative to the signal's mean square: under- or overflowing it is refused
    Bad("signal.dt", 2.2250738585e-313, "signal", "mean square", shown=0.0),
    Bad("signal.modes.0.amplitude", 1e200, "signal", "mean square", shown=float("inf")),
]


@pytest.mark.parametrize("bad", BAD, ids=[b.path + "=" + repr(b.value) for b in BAD])
def test_bad_values_are_refused_naming_field_and_value(bad):
    path, value, field, rule = bad[:4]
    doc = copy.deepcopy(study_doc())
    _set(doc, path, value)
    with pytest.raises(ConfigError) as info:
        parse_config(doc, "x.toml")
    assert info.value.field == field
    msg = str(info.value)
    assert msg.startswith(f"x.toml: {field} = {shown(bad)!r}: ") and rule in msg


def shown(bad: Bad):
    """The value a refusal of ``bad`` names."""
    return bad.value if bad.shown is SAME else bad.shown


def test_missing_required_field():
    doc = study_doc()
    del doc["sweep"]["seed"]
    with pytest.raises(ConfigError, match=r"sweep\.seed: missing \(required\)"):
        parse_config(doc)


def test_unreadable_and_invalid_toml(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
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


def test_kungs_column_range_ends_one_column_earlier():
    """Kung's shift equation on the r x n left subspace needs r - 1 >= n: c = N - n is valid
    for the others and refused, naming Kung, once Kung is among the methods."""
    doc = study_doc(columns=[196])
    assert parse_config(doc).sweep.columns == (196,)
    doc["estimate"]["methods"] = ["era", "kung"]
    with pytest.raises(ConfigError) as info:
        parse_config(doc)
    msg = str(info.value)
    assert "sweep.columns" in msg and "196" in msg and "kung needs one row more" in msg
    assert "valid column counts are 4 .. 195" in msg
