"""Every kernel over the whole float range and on degenerate data: exact scale invariance,
NaN poles (a counted failure) instead of an exception, rows that never affect each other."""

import numpy as np
import pytest

from bench.crb import crb
from bench.kernels import (
    ESTIMATORS,
    LOOP_ESTIMATORS,
    MIMO_ESTIMATORS,
    MIMO_LOOP_ESTIMATORS,
    estimate_poles,
)
from bench.pairing import paired_modes
from bench.signals import Mode, SignalModel

from .helpers import note_signal


def _fast(method):
    return lambda y, c, n: estimate_poles(y, c, n, (method,), "fast")[method]


def _fast_mimo(method):
    return lambda y, c, n: estimate_poles(y, c, n, (method,), "fast")[method]


SISO = {**ESTIMATORS, **{f"loop-{m}": f for m, f in LOOP_ESTIMATORS.items()},
        **{f"fast-{m}": _fast(m) for m in ESTIMATORS}}
MIMO = {**MIMO_ESTIMATORS, **{f"loop-{m}": f for m, f in MIMO_LOOP_ESTIMATORS.items()},
        **{f"fast-{m}": _fast_mimo(m) for m in MIMO_ESTIMATORS}}


def _noisy(rng, rows=3):
    sig = note_signal()
    return sig.clean() + 0.3 * rng.standard_normal((rows, sig.samples))


@pytest.mark.parametrize("name", list(SISO))
@pytest.mark.parametrize("power", [-300, 300])  # 2**±600: far outside the direct range
def test_scaling_by_a_power_of_two_changes_nothing_but_the_singular_values(rng, name, power):
    """y * 2**(2p) is exact, so the poles must be bit-identical and the singular values scale
    exactly; without rescaling inside, the Gram and SVD would under- or overflow."""
    kernel = SISO[name]
    y = _noisy(rng)
    ref = kernel(y, 80, 4)
    big = kernel(np.ldexp(y, 2 * power), 80, 4)
    assert np.isfinite(ref.poles).all()
    np.testing.assert_array_equal(big.poles, ref.poles)
    np.testing.assert_array_equal(big.singular_values, np.ldexp(ref.singular_values, 2 * power))


@pytest.mark.parametrize("name", list(MIMO))
def test_mimo_scaling_is_exact(rng, name):
    y = rng.standard_normal((2, 120, 2, 2)) + np.sin(0.3 * np.arange(120))[None, :, None, None]
    ref = MIMO[name](y, 50, 4)
    big = MIMO[name](np.ldexp(y, 1000), 50, 4)
    np.testing.assert_array_equal(big.poles, ref.poles)
    np.testing.assert_array_equal(big.singular_values, np.ldexp(ref.singular_values, 1000))


@pytest.mark.parametrize("name", list(SISO))
def test_a_zero_or_non_finite_signal_has_nan_poles_and_leaves_the_other_rows_alone(rng, name):
    kernel = SISO[name]
    y = _noisy(rng)
    mixed = np.concatenate([y[:1], np.zeros((1, y.shape[1])), y[1:]])
    ref, out = kernel(y, 80, 4), kernel(mixed, 80, 4)
    assert np.isnan(out.poles[1]).all() and (out.singular_values[1] == 0).all()
    np.testing.assert_array_equal(out.poles[[0, 2, 3]], ref.poles)
    np.testing.assert_array_equal(out.singular_values[[0, 2, 3]], ref.singular_values)
    single = kernel(np.zeros(y.shape[1]), 80, 4)
    assert single.poles.shape == (4,) and np.isnan(single.poles).all()
    broken = y.copy()
    broken[0, 5], broken[2, 7] = np.nan, np.inf  # refused at every entry point; still no crash
    out = kernel(broken, 80, 4)
    assert np.isnan(out.poles[[0, 2]]).all()
    np.testing.assert_array_equal(out.poles[1], ref.poles[1])


@pytest.mark.parametrize("name", list(MIMO))
def test_a_zero_or_non_finite_mimo_record_has_nan_poles(rng, name):
    kernel = MIMO[name]
    y = rng.standard_normal((3, 120, 2, 2)) + np.sin(0.3 * np.arange(120))[None, :, None, None]
    ref = kernel(y, 50, 4)
    mixed = y.copy()
    mixed[1] = 0.0
    mixed[2, 7, 1, 0] = np.nan
    out = kernel(mixed, 50, 4)
    assert np.isnan(out.poles[1:]).all()
    np.testing.assert_array_equal(out.poles[0], ref.poles[0])


def _impulses(shape):
    """An impulse at sample 0, a three-sample one (rank 3 below the order 4) and one at the
    last sample, each making an exactly rank-deficient Hankel matrix."""
    y = np.zeros((3, 200) + shape)
    y[(0, 0) + (0,) * len(shape)] = 1.0
    y[(1, slice(0, 3)) + (0,) * len(shape)] = [1.0, -0.5, 0.25]
    y[(2, -1) + (0,) * len(shape)] = 1.0
    return y


@pytest.mark.parametrize("method", list(ESTIMATORS))
@pytest.mark.parametrize("columns", [80, 130])  # column-side and row-side Gram
def test_rank_deficient_data_fall_back_to_the_plain_result(method, columns):
    """An impulse's Hankel matrix has rank below the order: the subspace iteration has nothing
    to filter below, so the fast path must hand it to the plain SVD and agree with it exactly
    (beyond the rank, every path's poles come from whatever null vectors LAPACK returns). In an
    impulse at the last sample no mode is found; the plain loop never raises."""
    y = _impulses(())
    fast = estimate_poles(y, columns, 4, (method,), "fast")[method]
    ref = ESTIMATORS[method](y, columns, 4)
    np.testing.assert_array_equal(fast.poles, ref.poles)
    np.testing.assert_array_equal(fast.singular_values, ref.singular_values[:, :4])
    sig = note_signal()
    assert np.isnan(paired_modes(fast.poles[2:], sig.dt, sig.true_poles)[1]).all()
    assert LOOP_ESTIMATORS[method](y, columns, 4).poles.shape == (3, 4)


@pytest.mark.parametrize("columns", [60, 140])
def test_rank_deficient_mimo_records_give_nan_poles_not_an_exception(columns):
    """A single non-zero sample at the end with a rank-one block makes ``I - g g^T`` in MSTD's
    shift exactly singular (this raised LinAlgError): NaN poles, on every path."""
    y = _impulses((2, 2))
    y[2, -1] = [[1.0, 0.0], [0.0, 0.0]]
    for name, kernel in MIMO.items():
        out = kernel(y, columns, 4)
        assert np.isnan(out.poles[2]).all(), name
    fast = estimate_poles(y, columns, 4, ("era", "mstd"), "fast")
    for m in ("era", "mstd"):
        ref = MIMO_ESTIMATORS[m](y, columns, 4)
        np.testing.assert_array_equal(fast[m].poles, ref.poles)
        np.testing.assert_array_equal(fast[m].singular_values, ref.singular_values[:, :4])


@pytest.mark.parametrize("columns", [60, 140])  # column-side and row-side Gram
@pytest.mark.parametrize("shape", [(1, 1), (1, 2), (2, 1)])
def test_rank_deficient_records_of_any_block_shape_fall_back_to_the_plain_mimo_result(shape,
                                                                                     columns):
    """The fast block path hands a rank-deficient record to the plain block-Hankel kernels in
    their own layout (a 1 x 1 block once went to them as a scalar record and raised): no
    exception, and the fast result is the plain one exactly."""
    y = _impulses(shape)
    fast = estimate_poles(y, columns, 4, ("era", "mstd"), "fast")
    for m in ("era", "mstd"):
        ref = MIMO_ESTIMATORS[m](y, columns, 4)
        np.testing.assert_array_equal(fast[m].poles, ref.poles)
        np.testing.assert_array_equal(fast[m].singular_values, ref.singular_values[:, :4])
        assert MIMO_LOOP_ESTIMATORS[m](y, columns, 4).poles.shape == (3, 4)


def test_crb_of_coincident_modes_is_nan_not_an_exception():
    """Two identical modes make the Fisher matrix exactly singular: no bound exists."""
    sig = SignalModel((Mode(1.0, 1.0, 0.02), Mode(1.0, 1.0, 0.02)), 0.2, 200, "rad/s")
    bound = crb(sig, 0.1)
    assert np.isnan(bound.damping).all() and np.isnan(bound.frequency_hz).all()
    ok = crb(note_signal(), 0.1)
    assert np.isfinite(ok.damping).all() and (ok.damping > 0).all()
