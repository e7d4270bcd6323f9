"""Block-Hankel ERA and MSTD: convention, exact recovery, the SISO case, a plain reference."""

import numpy as np
import pytest

from bench.config import load_config
from bench.crb import crb, mimo_crb
from bench.kernels import (
    MIMO_ESTIMATORS,
    MIMO_LOOP_ESTIMATORS,
    block_hankel,
    era,
    era_mimo,
    mstd,
    mstd_mimo,
)
from bench.shipped import shipped
from bench.sweep import run_sweep

from .helpers import mimo_signal, note_signal


def test_block_hankel_convention(rng):
    y = rng.standard_normal((40, 2, 3))
    h = block_hankel(y, 7)
    assert h.shape == (33 * 2, 8 * 3)
    for i in range(33):
        for j in range(8):
            np.testing.assert_array_equal(h[2 * i:2 * i + 2, 3 * j:3 * j + 3], y[i + j])


@pytest.mark.parametrize(("mimo", "siso"), [(era_mimo, era), (mstd_mimo, mstd)])
def test_siso_case_equals_siso_kernels(mimo, siso, noisy):
    y = noisy(note_signal().clean(), 0.3, 5)
    for c in (60, 100, 140):
        a, b = mimo(y[..., None, None], c, 4), siso(y, c, 4)
        np.testing.assert_allclose(np.sort_complex(a.poles), np.sort_complex(b.poles),
                                   rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(a.singular_values, b.singular_values, rtol=1e-12)


def plain_mimo_poles(y, columns, order, method):
    n, p, q = y.shape
    r = n - columns
    h = np.zeros((r * p, (columns + 1) * q))
    for i in range(r):
        for j in range(columns + 1):
            h[i * p:(i + 1) * p, j * q:(j + 1) * q] = y[i + j]
    if method == "era":
        h1, h2 = h[:, :-q], h[:, q:]
        u, s, vt = np.linalg.svd(h1)
        w = np.diag(s[:order] ** -0.5)
        return np.linalg.eigvals(w @ u[:, :order].T @ h2 @ vt[:order].T @ w)
    s2 = np.linalg.svd(h)[2][:order].T
    return np.linalg.eigvals(np.linalg.lstsq(s2[:-q], s2[q:], rcond=None)[0])


@pytest.mark.parametrize("table", [MIMO_ESTIMATORS, MIMO_LOOP_ESTIMATORS])
@pytest.mark.parametrize("method", ["era", "mstd"])
def test_against_a_plain_block_hankel_reference(method, table, rng):
    sig = mimo_signal()
    noise = rng.standard_normal((3, 200, 2, 2))
    y = sig.clean() + sig.noise_sigma(10.0) * noise
    kernel = table[method]
    for c in (50, 120):
        got = kernel(y, c, 4).poles
        for k in range(3):
            np.testing.assert_allclose(np.sort_complex(got[k]),
                                       np.sort_complex(plain_mimo_poles(y[k], c, 4, method)),
                                       rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("columns", [60, 100, 140])
def test_a_rank_deficient_record_gives_nan_poles_not_an_exception(columns):
    """One non-zero sample at the end, a rank-one block: MSTD's ``I - g g^T`` is exactly
    singular (this raised LinAlgError and stopped the sweep); as in SISO, NaN poles."""
    y = np.zeros((2, 200, 2, 2))
    y[0, -1, 0, 0] = 1.0
    y[1, -1] = [[1.0, 0.0], [0.0, 0.0]]
    for kernel in (era_mimo, mstd_mimo):
        assert np.isnan(kernel(y, columns, 4).poles).all()
    siso = np.zeros((1, 200))
    siso[0, -1] = 1.0
    assert np.isnan(mstd(siso, columns, 4).poles).all()


def test_mimo_bound_reduces_to_siso_and_scales():
    # the rank-one model of a 1 x 1 record is the SISO model (c = A exp(i phi))
    sig = note_signal()
    a, b = mimo_crb(sig, np.array([[0.3]])), crb(sig, 0.3)
    np.testing.assert_allclose(a.damping, b.damping, rtol=1e-10)
    np.testing.assert_allclose(a.frequency_hz, b.frequency_hz, rtol=1e-10)
    m = mimo_signal()
    a, b2 = crb(m, m.noise_sigma(10.0)), crb(m, 2 * m.noise_sigma(10.0))
    np.testing.assert_allclose(b2.damping, 2 * a.damping, rtol=1e-10)
    np.testing.assert_allclose(b2.frequency_hz, 2 * a.frequency_hz, rtol=1e-10)


def test_mimo_study_runs_and_noise_is_per_channel(tmp_path):
    import dataclasses

    cfg = load_config(shipped("mimo"))
    cfg = dataclasses.replace(cfg, sweep=dataclasses.replace(cfg.sweep, columns=(60, 140),
                                                              realisations=4))
    res = run_sweep(cfg, jobs=1)
    assert res.damping.shape == (2, 2, 2, 4, 2) and not np.isnan(res.damping).any()
    sig = cfg.signal
    sigma = sig.noise_sigma(10.0)
    power = np.mean(sig.clean() ** 2, axis=0)
    np.testing.assert_allclose(10 * np.log10(power / sigma**2), 10.0, atol=1e-12)
