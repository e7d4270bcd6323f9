"""The fast kernels against the plain full-SVD path: exactness, batching, fallback."""

import numpy as np
import pytest
from conftest import note_signal

from bench.kernels import era_loop, era_mstd, hankel_gram, mstd_loop, top_eigh
from bench.kernels import fast as fast_mod
from bench.sweep import paired_modes

FIG1_COLUMNS = list(range(60, 141, 2))


@pytest.mark.parametrize("structured_from", [10_000, 0])  # batched GEMM, then structured sums
def test_hankel_gram_equals_explicit_product(rng, monkeypatch, structured_from):
    monkeypatch.setattr(fast_mod, "_STRUCTURED_FROM", structured_from)
    y = rng.standard_normal((4, 90))
    for length, size in [(50, 41), (41, 50), (89, 2), (1, 90)]:
        h = np.lib.stride_tricks.sliding_window_view(y, length, axis=-1)[:, :size, :]
        expect = h @ np.swapaxes(h, -1, -2)
        np.testing.assert_allclose(hankel_gram(y, length, size), expect, rtol=0,
                                   atol=1e-13 * np.abs(expect).max())
    with pytest.raises(ValueError, match="length=60"):
        hankel_gram(y, 60, 40)


def test_hankel_gram_into_given_arrays_is_the_same_product(rng, monkeypatch):
    y = rng.standard_normal((3, 70))
    for structured_from in (10_000, 0):
        monkeypatch.setattr(fast_mod, "_STRUCTURED_FROM", structured_from)
        out, work = np.full((3, 31, 31), np.nan), np.full((3, 40, 31), np.nan)
        got = hankel_gram(y, 40, 31, out=out, work=work)
        assert got is out
        np.testing.assert_array_equal(got, hankel_gram(y, 40, 31))


def test_top_eigh_overwriting_its_input_gives_identical_results(rng, monkeypatch):
    # gaps from wide to narrow, so that the matrices converge at different steps and the
    # in-place compaction of the stack is exercised
    q, _ = np.linalg.qr(rng.standard_normal((8, 40, 40)))
    lam = np.concatenate([[40.0, 30.0, 20.0, 10.0], np.linspace(2.0, 0.01, 36)])
    scale = np.linspace(1.0, 4.5, 8)[:, None] ** np.r_[np.zeros(4), np.ones(36)][None, :]
    g = (q * (lam * scale)[:, None, :]) @ np.swapaxes(q, -1, -2)
    expect = top_eigh(g.copy(), 4)
    steps = []
    real_rr = fast_mod._rayleigh_ritz
    def counting(ga, x):
        steps.append(len(ga))
        return real_rr(ga, x)
    monkeypatch.setattr(fast_mod, "_rayleigh_ritz", counting)
    got = top_eigh(g, 4, overwrite=True)
    assert len(set(steps)) > 2  # the stack did shrink more than once
    for a, b in zip(got, expect, strict=True):
        np.testing.assert_array_equal(a, b)


def test_top_eigh_matches_full_eigh(rng):
    # PSD matrices with 4 dominant eigenvalues above a noise floor, as the Hankel Grams have
    q, _ = np.linalg.qr(rng.standard_normal((10, 50, 50)))
    lam = np.concatenate([[40.0, 30.0, 20.0, 10.0], np.linspace(2.0, 0.01, 46)])
    g = (q * lam[None, None, :]) @ np.swapaxes(q, -1, -2)
    w, x, ok = top_eigh(g, 4)
    assert ok.all()
    np.testing.assert_allclose(w[:, :4], np.broadcast_to(lam[:4], (10, 4)), rtol=1e-12)
    proj = x[:, :, :4] @ np.swapaxes(x[:, :, :4], -1, -2)
    exact = q[:, :, :4] @ np.swapaxes(q[:, :, :4], -1, -2)
    np.testing.assert_allclose(proj, exact, atol=1e-11)


def _modal(poles, sig):
    return paired_modes(poles, sig.dt, sig.true_poles)


@pytest.mark.parametrize("unit", ["rad/s", "Hz"])
def test_fast_equals_plain_full_svd_on_the_fig1_grid_and_at_0_db(unit):
    sig = note_signal(unit)
    rng = np.random.default_rng([20261213, 1 if unit == "Hz" else 0])
    e = rng.standard_normal((12, sig.samples))
    worst = 0.0
    for snr in (10.0, 5.0, 20.0, 0.0):
        y = sig.clean() + sig.noise_sigma(snr) * e
        for c in FIG1_COLUMNS:
            fast = era_mstd(y, c, 4)
            for method, loop in (("era", era_loop), ("mstd", mstd_loop)):
                fa, da = _modal(fast[method].poles, sig)
                fb, db = _modal(loop(y, c, 4).poles, sig)
                np.testing.assert_array_equal(np.isnan(da), np.isnan(db))
                ok = ~np.isnan(db)
                np.testing.assert_allclose(da[ok], db[ok], rtol=0, atol=1e-9)
                np.testing.assert_allclose(fa[ok], fb[ok], rtol=0, atol=1e-9)
                worst = max(worst, np.abs(da[ok] - db[ok]).max(), np.abs(fa[ok] - fb[ok]).max())
    assert worst < 1e-11  # the margin actually achieved, far inside the 1e-9 contract


def test_fast_singular_values_are_the_leading_ones(rng):
    sig = note_signal()
    y = sig.clean() + sig.noise_sigma(10.0) * rng.standard_normal((3, sig.samples))
    for c in (70, 130):
        f = era_mstd(y, c, 4)
        np.testing.assert_allclose(f["era"].singular_values, era_loop(y, c, 4).singular_values[:, :4],
                                   rtol=1e-11)
        np.testing.assert_allclose(f["mstd"].singular_values,
                                   mstd_loop(y, c, 4).singular_values[:, :4], rtol=1e-11)


@pytest.mark.parametrize("block", [4, fast_mod.BLOCK])  # 4: blocks of 4, 4, 1 share arrays
def test_batched_equals_single_and_independent_of_batch(rng, monkeypatch, block):
    monkeypatch.setattr(fast_mod, "BLOCK", block)
    sig = note_signal()
    y = sig.clean() + sig.noise_sigma(5.0) * rng.standard_normal((9, sig.samples))
    for c in (64, 100, 136):
        full = era_mstd(y, c, 4)
        parts = [era_mstd(y[k:k + 1], c, 4) for k in range(9)]
        for m in ("era", "mstd"):
            # bit for bit: each matrix iterates on its own, whatever else is in the batch
            np.testing.assert_array_equal(full[m].poles, np.concatenate([p[m].poles for p in parts]))
        nested = era_mstd(y.reshape(3, 3, -1), c, 4)
        np.testing.assert_array_equal(nested["era"].poles.reshape(9, 4), full["era"].poles)


def test_unconverged_matrices_fall_back_to_the_plain_svd(rng, monkeypatch):
    sig = note_signal()
    y = sig.clean() + sig.noise_sigma(0.0) * rng.standard_normal((5, sig.samples))
    real_top = fast_mod.top_eigh

    def never(g, n, start=None, **kw):
        w, x, ok = real_top(g, n, start, max_steps=0)
        return w, x, np.zeros_like(ok)

    monkeypatch.setattr(fast_mod, "top_eigh", never)
    for c in (80, 120):
        got = fast_mod.era_mstd(y, c, 4)
        from bench.kernels import era, mstd

        np.testing.assert_array_equal(got["era"].poles, era(y, c, 4).poles)
        np.testing.assert_array_equal(got["mstd"].poles, mstd(y, c, 4).poles)


def test_one_method_alone(rng):
    sig = note_signal()
    y = sig.clean() + 0.2 * rng.standard_normal((4, sig.samples))
    both = era_mstd(y, 90, 4)
    assert set(era_mstd(y, 90, 4, ("mstd",))) == {"mstd"}
    np.testing.assert_array_equal(era_mstd(y, 90, 4, ("era",))["era"].poles, both["era"].poles)


def test_row_side_shift_is_shift_matrix_of_the_right_singular_vectors(rng):
    # oracle: S2 = V from a full SVD of the r x (c+1) Hankel matrix, B by shift_matrix
    from bench.kernels import hankel, shift_matrix

    sig = note_signal()
    y = sig.clean() + sig.noise_sigma(10.0) * rng.standard_normal((3, sig.samples))
    columns, order = 120, 4  # r = N - c = 80 < c + 1: the row side
    rows = y.shape[-1] - columns
    h = hankel(y, columns)  # (B, r, c + 1)
    u, s, vt = np.linalg.svd(h, full_matrices=False)
    expect = shift_matrix(np.swapaxes(vt[:, :order], -1, -2))
    k = hankel_gram(y, columns, rows + 1)
    got = fast_mod._row_side_shift(k, y[:, columns:columns + rows], u[:, :, :order],
                                   s[:, :order] ** 2)
    np.testing.assert_allclose(got, expect, rtol=0, atol=1e-12)
