"""Noise models: AR(1) colouring against the plain recursion, its inverse, its covariance."""

import math

import numpy as np
import pytest

from bench.noise import WHITE, NoiseModel, NoiseModelError

PHIS = [0.5, 0.8, -0.6, 0.0, 0.999]


def loop_colour(w, phi, axis):
    """The recursion e_0 = w_0, e_j = phi e_{j-1} + sqrt(1 - phi^2) w_j, one sample at a time."""
    x = np.moveaxis(np.asarray(w, dtype=float), axis, 0)
    e = np.empty_like(x)
    s = math.sqrt(1.0 - phi * phi)
    for idx in np.ndindex(x.shape[1:]):
        prev = x[(0, *idx)]
        e[(0, *idx)] = prev
        for j in range(1, x.shape[0]):
            prev = phi * prev + s * x[(j, *idx)]
            e[(j, *idx)] = prev
    return np.moveaxis(e, 0, axis)


# SISO (realisations, N) and MIMO (realisations, N, outputs, inputs), time on axis 1; and a
# plain record with time last
SHAPES = [((5, 40), 1), ((3, 30, 2, 3), 1), ((17,), -1), ((4, 1), 1), ((2, 6, 3), -1)]


@pytest.mark.parametrize("phi", PHIS)
@pytest.mark.parametrize(("shape", "axis"), SHAPES)
def test_ar1_colour_equals_the_plain_recursion(phi, shape, axis, rng):
    w = rng.standard_normal(shape)
    e = NoiseModel("ar1", phi).colour(w, axis=axis)
    assert e.shape == w.shape
    np.testing.assert_allclose(e, loop_colour(w, phi, axis), rtol=0, atol=1e-13)


@pytest.mark.parametrize("phi", PHIS)
@pytest.mark.parametrize(("shape", "axis"), SHAPES)
def test_whiten_inverts_colour(phi, shape, axis, rng):
    noise = NoiseModel("ar1", phi)
    w = rng.standard_normal(shape)
    e = noise.colour(w, axis=axis)
    tol = 1e-13 if abs(phi) < 0.99 else 1e-11  # the division by sqrt(1 - phi^2) amplifies rounding
    np.testing.assert_allclose(noise.whiten(e, axis=axis), w, rtol=0, atol=tol)
    np.testing.assert_allclose(noise.colour(noise.whiten(w, axis=axis), axis=axis), w, rtol=0,
                               atol=tol)


def test_colour_filters_each_channel_along_its_own_time_axis(rng):
    # the MIMO record (R, N, p, q): channel (o, i) of the coloured noise is the colour of its
    # own white draws only; time on another axis gives another (and here, wrong) answer
    noise = NoiseModel("ar1", 0.7)
    w = rng.standard_normal((3, 25, 2, 2))
    e = noise.colour(w, axis=1)
    for r in range(3):
        for o in range(2):
            for i in range(2):
                np.testing.assert_allclose(e[r, :, o, i], noise.colour(w[r, :, o, i]), rtol=0,
                                           atol=1e-14)
    assert np.abs(noise.colour(w, axis=2) - e).max() > 0.1


def test_white_returns_the_draws_themselves(rng):
    w = rng.standard_normal((4, 30, 2, 2))
    assert WHITE.colour(w, axis=1) is w
    assert WHITE.whiten(w, axis=1) is w
    np.testing.assert_array_equal(WHITE.correlation(5), np.eye(5))


def test_phi_zero_ar1_is_white(rng):
    w = rng.standard_normal((3, 50))
    np.testing.assert_array_equal(NoiseModel("ar1", 0.0).colour(w, axis=1), w)
    np.testing.assert_array_equal(NoiseModel("ar1", 0.0).whiten(w, axis=1), w)


@pytest.mark.parametrize("phi", [0.5, 0.8, -0.6])
def test_prefix_property(phi, rng):
    # causal: the noise of a shorter record is a prefix of the noise of the longer one
    noise = NoiseModel("ar1", phi)
    w = rng.standard_normal((6, 200, 2, 2))
    full = noise.colour(w, axis=1)
    for m in (1, 2, 57, 199):
        np.testing.assert_array_equal(noise.colour(w[:, :m], axis=1), full[:, :m])
        np.testing.assert_array_equal(noise.whiten(full[:, :m], axis=1),
                                      noise.whiten(full, axis=1)[:, :m])


def test_empty_records(rng):
    noise = NoiseModel("ar1", 0.5)
    assert noise.colour(np.empty((3, 0)), axis=1).shape == (3, 0)
    assert noise.whiten(np.empty((0,))).shape == (0,)
    with pytest.raises(np.exceptions.AxisError):
        noise.colour(np.ones((2, 3)), axis=2)


@pytest.mark.parametrize("phi", [0.8, -0.6])
def test_empirical_covariance_is_phi_to_the_lag(phi, rng):
    # Monte Carlo calibration. Over R draws the mean of e_i e_j estimates C_ij = phi^|i-j|
    # with standard error sqrt((C_ii C_jj + C_ij^2) / R) (Isserlis); R = 40000 puts it below
    # 0.0071, and every entry must lie within 5 of its standard errors (a false alarm over the
    # 55 distinct entries has probability < 4e-5; the seed is fixed anyway). A missing
    # sqrt(1 - phi^2) (variance 2.8 at phi = 0.8) or a wrong lag structure is far outside.
    noise = NoiseModel("ar1", phi)
    n, r = 10, 40_000
    e = noise.colour(rng.standard_normal((r, n)), axis=1)
    emp = e.T @ e / r
    c = noise.correlation(n)
    se = np.sqrt((np.outer(np.diag(c), np.diag(c)) + c**2) / r)
    assert np.all(np.abs(emp - c) < 5.0 * se), np.abs(emp - c) / se
    np.testing.assert_allclose(c[0], phi ** np.arange(n), rtol=1e-15)


@pytest.mark.parametrize("phi", [0.5, 0.8, -0.6, 0.0])
def test_whitening_matrix_factors_the_inverse_correlation(phi):
    # C^-1 = W^T W with W the matrix of whiten; C^-1 tridiagonal (the closed form of the
    # AR(1) precision matrix)
    n = 12
    noise = NoiseModel("ar1", phi)
    w_mat = noise.whiten(np.eye(n), axis=0)
    c = noise.correlation(n)
    prec = np.diag(np.r_[1.0, np.full(n - 2, 1.0 + phi**2), 1.0])
    prec -= phi * (np.eye(n, k=1) + np.eye(n, k=-1))
    prec /= 1.0 - phi**2
    np.testing.assert_allclose(w_mat.T @ w_mat, prec, rtol=0, atol=1e-13)
    np.testing.assert_allclose(np.linalg.inv(c), prec, rtol=0, atol=1e-12)
    # and colour is the factor L with C = L L^T
    l_mat = noise.colour(np.eye(n), axis=0)
    np.testing.assert_allclose(l_mat @ l_mat.T, c, rtol=0, atol=1e-14)


@pytest.mark.parametrize(("kwargs", "field", "value"), [
    ({"kind": "pink"}, "kind", "pink"),
    ({"kind": "AR1", "phi": 0.5}, "kind", "AR1"),
    ({"kind": 1}, "kind", 1),
    ({"kind": "ar1", "phi": 1.0}, "phi", 1.0),
    ({"kind": "ar1", "phi": -1.0}, "phi", -1.0),
    ({"kind": "ar1", "phi": 1.5}, "phi", 1.5),
    ({"kind": "ar1", "phi": float("nan")}, "phi", None),
    ({"kind": "ar1", "phi": float("inf")}, "phi", float("inf")),
    ({"kind": "ar1", "phi": "0.5"}, "phi", "0.5"),
    ({"kind": "ar1", "phi": True}, "phi", True),
    ({"kind": "ar1", "phi": None}, "phi", None),
    ({"kind": "white", "phi": 0.3}, "phi", 0.3),
])
def test_bad_noise_model_is_rejected_naming_the_field_and_value(kwargs, field, value):
    with pytest.raises(ValueError, match=rf"NoiseModel\.{field} = ") as info:
        NoiseModel(**kwargs)
    assert isinstance(info.value, NoiseModelError)
    assert info.value.field == field
    assert repr(kwargs.get(field)) in str(info.value)
    if value is not None:
        assert info.value.value == value


def test_good_noise_models():
    assert NoiseModel() == WHITE == NoiseModel("white", 0.0)
    assert NoiseModel("ar1", np.float64(-0.25)).phi == -0.25
    assert type(NoiseModel("ar1", 0).phi) is float
    with pytest.raises(NoiseModelError, match=r"correlation\(n\) = -1"):
        WHITE.correlation(-1)
