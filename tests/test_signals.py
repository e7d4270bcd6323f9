import numpy as np
import pytest

from bench.signals import standard_noise

from .helpers import note_signal


def test_clean_signal_closed_form():
    sig = note_signal()
    y = sig.clean()
    assert y[0] == 0.0  # sample 0 is t = 0, where every sine vanishes
    t = 7 * 0.2
    expect = sum(
        a * np.exp(-0.02 * w * t) * np.sin(np.sqrt(1 - 0.02**2) * w * t)
        for a, w in [(1.0, 1.0), (1.2, 1.2)]
    )
    assert y[7] == pytest.approx(expect, rel=1e-14)


def test_hz_reading_is_two_pi_f():
    np.testing.assert_allclose(note_signal("Hz").omega, 2 * np.pi * np.array([1.0, 1.2]))
    np.testing.assert_allclose(note_signal("Hz").frequency_hz, [1.0, 1.2])
    np.testing.assert_allclose(note_signal("rad/s").frequency_hz, np.array([1.0, 1.2]) / (2 * np.pi))


@pytest.mark.parametrize("snr_db", [-5.0, 0.0, 10.0, 20.0])
def test_sigma_realises_the_notes_snr(snr_db):
    sig = note_signal()
    y = sig.clean()
    sigma = sig.noise_sigma(snr_db)
    assert 10 * np.log10(np.sum(y**2) / (sig.samples * sigma**2)) == pytest.approx(snr_db, abs=1e-12)


def test_noise_is_a_function_of_seed_and_k_only():
    a = standard_noise(3, [0, 1, 2, 3, 4], 50)
    b = standard_noise(3, [4, 2], 50)
    np.testing.assert_array_equal(b, a[[4, 2]])
    np.testing.assert_array_equal(a[1], np.random.default_rng([3, 1]).standard_normal(50))
    assert not np.array_equal(standard_noise(4, [1], 50)[0], a[1])
