"""The worked examples on measured records (results/identify/real/) against their references.

The committed identification results (written by results/identify/analyse.sh) must agree with the
reference modes that reference.py computes by classical single-mode methods sharing nothing with
the subspace code; and those methods must recover known modes from synthetic records, so that a
disagreement points at the identification, not at the reference.
"""

import csv
import importlib.util
from pathlib import Path

import numpy as np
import pytest

REAL = Path(__file__).resolve().parents[1] / "results" / "identify" / "real"


def _rows(path):
    with open(path, encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def reference():
    spec = importlib.util.spec_from_file_location("identify_reference", REAL / "reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _pairs(name, record=None):
    """(reference row, nearest identified mode) for every reference mode of a record."""
    path = REAL / f"{name}_modes.csv"
    if not path.exists():
        pytest.skip(f"{path.name} is written by analyse.sh once identify has --excitation "
                    "and --input")
    modes = {r["mode"]: r for r in _rows(path)}.values()
    assert modes, f"{name}_modes.csv holds no mode"
    return [(ref, min(modes, key=lambda m: abs(float(m["frequency_hz"])
                                                 - float(ref["frequency_hz"]))))
            for ref in _rows(REAL / f"reference_{record or name}.csv")]


@pytest.mark.parametrize("name", ["hammer", "hammer_forced"])
def test_the_hammer_test_modes_agree_with_the_band_pass_decay_references(name):
    # Each quantity within 1.5 x the reference's range over the two hits and two sensors (its
    # own repeatability), or within a floor where that range is smaller: 0.1 % in frequency
    # (the record's modes stiffen slightly as they decay; the reference fits 1.1-6.4 s after the
    # hit, the identification all 8 s, and identify over the reference's span moves 19.76 Hz by
    # +0.03 %), 10 % in damping (room for the reporting order's choice). The same for the free
    # response alone (hammer) and for the force and response together (hammer_forced).
    pairs = _pairs(name, "hammer")
    assert len(pairs) == 3
    for ref, ours in pairs:
        fr, zr = float(ref["frequency_hz"]), float(ref["damping"])
        f, z = float(ours["frequency_hz"]), float(ours["damping"])
        assert abs(f - fr) <= max(1.5 * float(ref["frequency_spread"]), 1e-3 * fr), (fr, f)
        assert abs(z - zr) <= max(1.5 * float(ref["damping_spread"]), 0.1 * zr), (fr, zr, z)


def test_the_slab_mode_agrees_with_the_efdd_reference():
    # Frequency within 2 %: on this walked-on floor the independent methods disagree among
    # themselves by 1.8 % (EFDD 17.65 Hz; pyOMA2 1.4.3's SSI-cov 17.73-17.76 Hz and FSDD
    # 17.97 Hz on the three axes). Damping within 1.5 x the EFDD's range over its bell widths
    # (0.66 points; the peers give 2.9 and 3.2 %): the walking and jumping excitation is
    # neither white nor stationary, so no method is exact here. Damping near zero, as a free
    # decay's identification gives on such a record, fails by a wide margin.
    ((ref, ours),) = _pairs("slab")
    fr, zr = float(ref["frequency_hz"]), float(ref["damping"])
    assert abs(float(ours["frequency_hz"]) - fr) <= 2e-2 * fr
    assert abs(float(ours["damping"]) - zr) <= 1.5 * float(ref["damping_spread"])


def test_the_band_pass_decay_recovers_two_close_modes_of_a_synthetic_hammer_record(reference):
    # The hammer record's two close modes (1.4 Hz apart) at its rate, length and noise level.
    dt, n = 0.000977, 8092
    t = np.arange(n) * dt
    x = np.zeros(n)
    for f, z, a in ((19.76, 0.0026, 1.0), (21.15, 0.0020, 0.8)):
        w = 2 * np.pi * f
        x += a * np.exp(-z * w * t) * np.cos(w * np.sqrt(1 - z * z) * t + 0.3)
    x += 0.013 * np.random.default_rng(7).standard_normal(n)
    for f, z in ((19.76, 0.0026), (21.15, 0.0020)):
        fe, ze = reference.bandpass_decay(x, dt, f, 0.6)[:2]
        assert abs(fe - f) <= 2e-4 * f
        assert abs(ze - z) <= 0.03 * z


def test_the_efdd_recovers_the_damping_of_a_synthetic_ambient_record(reference):
    # A discrete single-mode system driven by white noise (its poles those of a 17.7 Hz mode
    # with 3.5 % damping), the slab record's rate and length; EFDD's bias and scatter at this
    # length are about 10 %, hence the tolerance.
    dt, n, f, z = 1 / 425.08, 16384, 17.7, 0.035
    pole = np.exp(dt * 2 * np.pi * f * (-z + 1j * np.sqrt(1 - z * z)))
    e = np.random.default_rng(3).standard_normal(n + 2000)
    y = np.zeros_like(e)
    a1, a2 = 2 * pole.real, -abs(pole) ** 2
    for k in range(2, len(e)):
        y[k] = a1 * y[k - 1] + a2 * y[k - 2] + e[k]
    fe, ze = reference.efdd(y[2000:], dt, f, 2.0)
    assert abs(fe - f) <= 5e-3 * f
    assert abs(ze - z) <= 0.2 * z
