"""Warnings for traps in a record: each detector on its own and through bench.identify."""

import warnings

import numpy as np
import pytest

import bench
from bench.identification import traps


def _modes(t, modes, shape=None):
    """Sum of damped sines sin(w_d t) e^{-zeta w t} (each (a, f, zeta)) at times t (s)."""
    out = np.zeros((len(t), 1 if shape is None else len(shape[0])))
    for k, (a, f, z) in enumerate(modes):
        w = 2 * np.pi * f
        sig = a * np.exp(-z * w * t) * np.sin(w * np.sqrt(1 - z * z) * t) * (t >= 0)
        out += sig[:, None] * (1.0 if shape is None else np.asarray(shape[k])[None, :])
    return out


def _notes(y, **kw):
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        r = bench.identify(y, **kw)
    return r, [str(w.message) for w in got if isinstance(w.message, bench.api.IdentifyWarning)]


DT = 0.01
TWO = [(1.0, 3.0, 0.02), (0.5, 7.9, 0.01)]


def test_a_quiet_pre_trigger_segment_is_warned_about_with_its_start():
    rng = np.random.default_rng(5)
    t = (np.arange(1100) - 100) * DT  # 100 quiet samples, then the impulse response
    y = _modes(t, TWO)[:, 0] + 1e-4 * rng.standard_normal(len(t))
    _, notes = _notes(y, dt=DT, order=4)
    quiet = [n for n in notes if "quiet for its first" in n]
    assert len(quiet) == 1
    begin = traps.quiet_start(y[:, None])[1]
    assert 100 <= begin <= 102 and f"--start {begin}" in quiet[0]
    # the same response without the pre-trigger segment, and a slow one rising from zero
    assert traps.quiet_start(y[100:, None]) is None
    slow = _modes(np.arange(4000) * 0.001, [(1.0, 0.3, 0.01)])
    assert traps.quiet_start(slow) is None
    _, notes = _notes(y[begin:], dt=DT, order=4)
    assert not [n for n in notes if "quiet" in n]


def test_a_feed_through_sample_zero_is_warned_about():
    t = np.arange(2000) * DT
    h = _modes(t, TWO)[:, 0] + 1e-4 * np.random.default_rng(6).standard_normal(len(t))
    with_d = h.copy()
    with_d[0] += 0.3  # a discrete impulse response's direct term D
    r_d, notes = _notes(with_d, dt=DT, order=4)
    hit = [n for n in notes if "sample 0" in n]
    assert len(hit) == 1 and "--start 1" in hit[0]
    assert traps.feed_through(h[:, None], np.exp(np.array(
        [complex(-z * 2 * np.pi * f, 2 * np.pi * f * np.sqrt(1 - z * z)) for _, f, z in TWO]
        + [complex(-z * 2 * np.pi * f, -2 * np.pi * f * np.sqrt(1 - z * z)) for _, f, z in TWO])
        * DT)) is None
    _, clean = _notes(h, dt=DT, order=4)
    assert not [n for n in clean if "sample 0" in n]
    # following the advice removes the bias D gave
    r_1, _ = _notes(with_d[1:], dt=DT, order=4)
    assert np.abs(r_1.damping - [0.02, 0.01]).max() < np.abs(r_d.damping - [0.02, 0.01]).max()


def test_sample_zero_is_not_called_a_feed_through_when_the_order_leaves_modes_out():
    # three modes with four channels, each starting at its own phase, fitted at order 2: the
    # residual is the two modes left out, largest at the start, so sample 0 is far off the fit
    # in standard errors of a white residual, but no farther than the samples after it
    rng = np.random.default_rng(3)
    t = np.arange(3000) * 0.02
    y = np.zeros((len(t), 4))
    for (f, z, ph), shape in zip([(1.0, 0.01, 0.5), (2.3, 0.02, 1.0), (3.9, 0.015, 2.0)],
                                 rng.standard_normal((3, 4)), strict=True):
        w = 2 * np.pi * f
        y += np.outer(np.exp(-z * w * t) * np.sin(w * np.sqrt(1 - z * z) * t + ph), shape)
    y += 0.01 * rng.standard_normal(y.shape)
    _, notes = _notes(y, dt=0.02, axis=0, channel_axis=1, order=2)
    assert not [n for n in notes if "sample 0" in n]
    # the same record with a direct term on sample 0 of channel 2, at the right order
    y[0, 1] += 0.5
    _, notes = _notes(y, dt=0.02, axis=0, channel_axis=1, order=6)
    hit = [n for n in notes if "sample 0" in n]
    assert len(hit) == 1 and "channel 2" in hit[0]


def test_a_harmonic_of_another_mode_is_warned_about():
    t = np.arange(3000) * DT
    w = 2 * np.pi * 3.74
    # a fundamental and its second harmonic (twice the frequency, twice the decay rate)
    y = np.exp(-0.01 * w * t) * np.sin(w * t) + 0.1 * np.exp(-0.02 * w * t) * np.sin(2 * w * t)
    y += 1e-4 * np.random.default_rng(7).standard_normal(len(t))
    r, notes = _notes(y, dt=DT, order=4)
    hit = [n for n in notes if "harmonic" in n]
    assert len(hit) == 1 and "mode 2 (7.4804 Hz) is 2.0000 times mode 1 (3.7402 Hz)" in hit[0]
    assert "decays 2 times as fast" in hit[0]
    # two modes at a ratio of 2.1 are not
    _, notes = _notes(_modes(t, [(1.0, 3.74, 0.01), (0.1, 7.854, 0.01)])[:, 0], dt=DT, order=4)
    assert not [n for n in notes if "harmonic" in n]
    s = np.array([-1 + 10j, -2 + 20.05j, -1 + 31j])
    assert [p[:3] for p in traps.harmonic_pairs(s)] == [(0, 1, 2)]


def test_a_time_skew_between_channels_is_warned_about_with_its_delay():
    shapes = [(1.0, 0.8, 0.5), (0.9, -0.4, -0.8), (0.5, -0.9, 0.7)]
    modes = [(1.0, 2.5, 0.01), (0.6, 7.0, 0.01), (0.4, 12.0, 0.01)]
    t = np.arange(3000) * DT
    y = _modes(t, modes, shapes)
    late = _modes(t - DT, modes, shapes)  # channel 2 a sample late
    y[:, 1] = late[:, 1]
    y += 1e-5 * np.random.default_rng(8).standard_normal(y.shape)
    r, notes = _notes(y, dt=DT, order=6, axis=0, channel_axis=1)
    assert r.mpc.min() < 0.9
    hit = [n for n in notes if "time skew" in n]
    assert len(hit) == 1 and "channel 2 about +" in hit[0]
    lag = float(hit[0].split("channel 2 about ")[1].split()[0])
    assert abs(lag - 1.0) < 0.05
    # aligned channels: no warning
    _, notes = _notes(_modes(t, modes, shapes), dt=DT, order=6, axis=0, channel_axis=1)
    assert not [n for n in notes if "time skew" in n]


def test_a_frequency_drift_between_the_halves_is_warned_about():
    t = np.arange(8000) * DT
    f = 3.717 + (3.815 - 3.717) * t / t[-1]  # a frame whose frequency rises as it decays
    phase = 2 * np.pi * np.cumsum(f) * DT
    y = np.exp(-0.002 * 2 * np.pi * 3.7 * t) * np.sin(phase)
    y += 1e-3 * np.random.default_rng(9).standard_normal(len(t))
    r, notes = _notes(y, dt=DT, order=2)
    hit = [n for n in notes if "first half" in n]
    assert len(hit) == 1 and "identify the halves" in hit[0]
    # a linear decay at the same noise: none
    _, notes = _notes(_modes(t, [(1.0, 3.75, 0.002)])[:, 0]
                      + 1e-3 * np.random.default_rng(9).standard_normal(len(t)), dt=DT, order=2)
    assert not [n for n in notes if "first half" in n]
    full, first, second = np.array([3.76]), np.array([3.72]), np.array([3.81])
    assert traps.halves_drift(full, first, second, np.array([1e-3])).tolist() == [True]
    assert traps.halves_drift(full, first, second, np.array([0.1])).tolist() == [False]
    assert traps.halves_drift(full, first, first * 1.004, np.array([1e-4])).tolist() == [False]
    # a mode too weak in a half to compare
    s, c = np.array([-0.5 + 20j]), np.array([[1e-3]])
    assert np.isinf(traps.halves_scale(s, c, np.array([1.0]), DT, 4000)).all()


def test_the_mean_of_a_slow_decay_is_not_called_an_offset():
    t = np.arange(400) * 0.05
    y = _modes(t, [(1.0, 0.02, 0.02), (0.5, 1.7, 0.02)])[:, 0]
    assert abs(y.mean()) > 2 * y.std()  # under half a cycle of the slow mode
    r, notes = _notes(y, dt=0.05, order=4)
    np.testing.assert_allclose(r.frequency_hz, [0.02, 1.7], rtol=1e-6)
    assert not [n for n in notes if "mean" in n]
    # the advice would have cost the slow mode
    lost, _ = _notes(y, dt=0.05, order=4, detrend="mean")
    assert abs(lost.frequency_hz[0] - 0.02) > 0.01
    # a real offset the order has no room for is still warned about, with the new advice
    _, notes = _notes(_modes(t, [(1.0, 0.9, 0.02), (0.5, 1.7, 0.02)])[:, 0] + 1.0,
                      dt=0.05, order=4)
    hit = [n for n in notes if "mean" in n or "real pole" in n]
    assert hit and ("raise the order by 2" in hit[0])


@pytest.mark.parametrize("mpc", [0.95, 1.0])
def test_time_skew_needs_a_low_mpc(mpc):
    phi = np.array([[1, np.exp(0.1j)], [1, np.exp(0.3j)]])
    assert traps.time_skew(phi, np.array([1.0, 3.0]), np.array([mpc, mpc])) is None
