"""Every estimator, on every path: noise-free exact recovery and batched equals single.

The estimators: the built-ins by batched LAPACK (``svd``, :data:`bench.kernels.ESTIMATORS`),
by one plain SVD per record (``loop``, :data:`bench.kernels.LOOP_ESTIMATORS`) and by the fast
Gram paths (``fast``, :func:`bench.kernels.estimate_poles`), block-Hankel ERA and MSTD on the
same three paths (``mimo-*``), and the impulse peers of :mod:`bench.peers` (skipped where their
package is not installed).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import pytest

from bench import peers
from bench.kernels import (
    ESTIMATORS,
    LOOP_ESTIMATORS,
    MIMO_ESTIMATORS,
    MIMO_LOOP_ESTIMATORS,
    estimate_poles,
)
from bench.kernels import fast as fast_mod
from bench.pairing import paired_modes

from .helpers import largest_gap, mimo_signal, note_signal


class Estimator(NamedTuple):
    """One estimator on one path, as ``poles(y, columns, order, dt) -> (poles, singular
    values or None)``."""

    run: Callable
    mimo: bool = False
    exact: bool = False  # batched equals single bit for bit (else to 1e-12)
    nested: bool = True  # takes a nested batch (R1, R2, N, ...)
    blocked: bool = False  # works in blocks of fast_mod.BLOCK records


def _table(table):
    def make(method):
        def run(y, columns, order, dt):
            est = table[method](y, columns, order)
            return est.poles, est.singular_values
        return run
    return make


def _fast(method):
    def run(y, columns, order, dt):
        est = estimate_poles(y, columns, order, (method,), "fast")[method]
        return est.poles, est.singular_values
    return run


def _peer(name):
    def run(y, columns, order, dt):
        pytest.importorskip(peers.PEERS[name].distribution, reason=f"{name} is not installed")
        return peers.PEERS[name].estimate(y, columns=columns, order=order, dt=dt), None
    return run


EVERY = {
    **{f"{m}-svd": Estimator(_table(ESTIMATORS)(m)) for m in ESTIMATORS},
    **{f"{m}-loop": Estimator(_table(LOOP_ESTIMATORS)(m)) for m in LOOP_ESTIMATORS},
    # each matrix iterates on its own, whatever else is in the batch
    **{f"{m}-fast": Estimator(_fast(m), exact=True, blocked=True) for m in ESTIMATORS},
    **{f"mimo-{m}-svd": Estimator(_table(MIMO_ESTIMATORS)(m), mimo=True) for m in MIMO_ESTIMATORS},
    **{f"mimo-{m}-loop": Estimator(_table(MIMO_LOOP_ESTIMATORS)(m), mimo=True)
       for m in MIMO_LOOP_ESTIMATORS},
    **{f"mimo-{m}-fast": Estimator(_fast(m), mimo=True, exact=True, nested=False,
                                     blocked=True)
       for m in MIMO_ESTIMATORS},
    # the output-only peers take stationary records, not impulse responses: test_peers_ambient
    **{n: Estimator(_peer(n), exact=True, nested=False) for n, p in peers.PEERS.items()
       if p.excitations == ("impulse",)},
}
CASES = [pytest.param(e, id=name) for name, e in EVERY.items()]


def test_every_estimator_is_here():
    assert {n for n in EVERY if n.endswith("-svd") and not n.startswith("mimo-")} \
        == {f"{m}-svd" for m in ESTIMATORS} and set(ESTIMATORS) == set(LOOP_ESTIMATORS)
    assert set(MIMO_ESTIMATORS) == set(MIMO_LOOP_ESTIMATORS) == {"era", "mstd"}


@pytest.mark.parametrize("columns", [40, 60, 77, 100, 123, 140, 160])
@pytest.mark.parametrize("estimator", CASES)
def test_noise_free_exact_recovery(estimator, columns):
    """Frequency and damping of each mode to 1e-9 (relative), and the poles exp(s dt) to 1e-9,
    in rad/s and in Hz (the MIMO study's own signal for block-Hankel records)."""
    signals = [mimo_signal()] if estimator.mimo else [note_signal("rad/s"), note_signal("Hz")]
    for sig in signals:
        z, _ = estimator.run(sig.clean()[None], columns, 4, sig.dt)
        f, d, _ = paired_modes(z, sig.dt, sig.true_poles)
        np.testing.assert_allclose(f[0], sig.frequency_hz, rtol=1e-9, atol=0)
        np.testing.assert_allclose(d[0], sig.damping, rtol=1e-9, atol=0)
        truth = np.exp(np.concatenate([sig.true_poles, sig.true_poles.conj()]) * sig.dt)
        assert largest_gap(truth, z[0]) < 1e-9


@pytest.mark.parametrize("estimator", CASES)
def test_batched_equals_single(estimator, noisy, monkeypatch):
    """Each record of a batch gives what it gives alone: poles in the same order (and the
    singular values), bit for bit on the fast paths and for the peers, else to 1e-13; on the
    column side (c = 64) and the row side (c = 136) of the Hankel matrix. The fast paths in one
    block and in blocks of two (5 records: blocks of 2, 2 and 1 share their arrays); a nested
    batch (R1, R2, ...) is the flat one reshaped."""
    sig = mimo_signal() if estimator.mimo else note_signal()
    y = noisy(sig.clean(), sig.noise_sigma(5.0), 5)
    same = (np.testing.assert_array_equal if estimator.exact else
            lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-15))
    for c in (64, 136):
        singles = [estimator.run(y[k:k + 1], c, 4, sig.dt) for k in range(len(y))]
        for block in (fast_mod.BLOCK, 2) if estimator.blocked else (fast_mod.BLOCK,):
            monkeypatch.setattr(fast_mod, "BLOCK", block)
            z, sv = estimator.run(y, c, 4, sig.dt)
            assert z.shape == (5, 4) and np.isfinite(z).all()
            for k, (zk, svk) in enumerate(singles):
                same(z[k:k + 1], zk)
                if sv is not None:
                    same(sv[k:k + 1], svk)
        if estimator.nested:
            zn, svn = estimator.run(np.stack([y[:2], y[2:4]]), c, 4, sig.dt)
            assert zn.shape == (2, 2, 4)
            np.testing.assert_array_equal(zn.reshape(4, 4), z[:4])
            if sv is not None:
                np.testing.assert_array_equal(svn.reshape(4, -1), sv[:4])
