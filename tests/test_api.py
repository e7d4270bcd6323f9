import numpy as np
import pytest
from conftest import note_signal

import bench


@pytest.mark.parametrize("method", ["era", "mstd"])
def test_identify_noise_free(method):
    sig = note_signal()
    r = bench.identify(sig.clean(), dt=0.2, order=4, columns=100, method=method)
    np.testing.assert_allclose(r.frequency_hz, sig.frequency_hz, rtol=1e-9)  # ascending
    np.testing.assert_allclose(r.damping, sig.damping, rtol=1e-9)
    np.testing.assert_allclose(r.poles, sig.true_poles, rtol=1e-9)
    assert r.singular_values.shape == (100,)
    assert r.singular_values[3] > 1e8 * r.singular_values[4]  # rank 4 without noise


def test_identify_batch_equals_single(rng):
    sig = note_signal()
    y = sig.clean() + 0.3 * rng.standard_normal((4, 200))
    b = bench.identify(y, dt=0.2, order=4, columns=80, method="mstd")
    assert b.frequency_hz.shape == (4, 2)
    for k in range(4):
        s = bench.identify(y[k], dt=0.2, order=4, columns=80, method="mstd")
        np.testing.assert_allclose(b.frequency_hz[k], s.frequency_hz, rtol=1e-13)
        np.testing.assert_allclose(b.damping[k], s.damping, rtol=1e-12)


def test_identify_pads_missing_pairs_with_nan():
    # a single decaying exponential: at order 2 the only pole is real, no oscillatory pair
    y = np.exp(-0.1 * np.arange(50))
    r = bench.identify(y, dt=0.1, order=2, columns=20, method="era")
    assert r.frequency_hz.shape == (1,) and np.isnan(r.frequency_hz).all()


@pytest.mark.parametrize(("kw", "match"), [
    ({"method": "prony"}, "method='prony'"),
    ({"order": 3}, "order=3"),
    ({"dt": 0.0}, "dt=0.0"),
    ({"columns": 199}, "columns=199"),
])
def test_identify_bad_arguments(kw, match):
    args = {"dt": 0.2, "order": 4, "columns": 100, "method": "era", **kw}
    with pytest.raises(ValueError, match=match):
        bench.identify(note_signal().clean(), **args)


def test_identify_refuses_nan():
    y = note_signal().clean()
    y[5] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        bench.identify(y, dt=0.2, order=4, columns=100)
