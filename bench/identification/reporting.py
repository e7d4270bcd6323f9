"""Each physical mode of a stabilisation diagram reported from its own cluster of stable poles.

A diagram's physical modes appear at different orders: a strong mode is stable from a low order,
a weak one only where the order has room for it. Reporting every mode at one order, the lowest
holding all of them, lets the weakest mode choose the order for the strongest, whose pole may
have split there (the model spends a second pole on its deviations from one damped exponential,
and the damping of either pole is then not the mode's). So each mode is reported from its own
cluster: its **median pole**, the cluster's pole of median damping ratio (the lower of the two
middle ones for an even count), at the order it was found at. The median is taken over damping
because damping is the parameter a split or a neighbouring spurious pole moves most (the
frequency of a split pole barely moves), and a pole of the cluster is taken rather than the
medians of frequency and damping separately, so that the frequency, the damping, the residues
and shapes all belong to one identified pole. Fitting tools do the same in their automated
clustering: koma (Kvåle's ``koma.clustering``) and pyOMA2 describe each cluster by the median of
its poles' parameters; the pole itself, not a mix of medians, is what a bootstrap can re-estimate
the same way (:func:`median_pole_rows`).

Residues, shapes, MPC, MAC and energy then come from one least-squares fit of the record with the
reported poles in place of the modes' poles at the diagram's own order (the order's other poles
kept: an offset, a split pole's partner, poles fitted to noise, so that the residual is the
record's noise): they are the amplitudes of the poles reported, whatever order each was found
at, and that fit is the model the bootstrap simulates.

References
----------
E. Reynders, J. Houbrechts and G. De Roeck, "Fully automated (operational) modal analysis",
*Mechanical Systems and Signal Processing* 29, 228-250, 2012 (clusters of stable poles).
"""

from __future__ import annotations

import numpy as np

from .stabilisation import Stabilisation


def median_index(damping: np.ndarray) -> int:
    """Index of the median element of ``damping`` (the lower middle one for an even count).

    Ties keep their order (a stable sort), so of equal dampings the lowest order is taken.
    """
    rank = np.argsort(damping, kind="stable")
    return int(rank[(len(rank) - 1) // 2])


def mode_picks(stab: Stabilisation, local: np.ndarray) -> dict:
    """Each physical mode's median pole and the orders of its cluster.

    Returns
    -------
    dict
        ``order`` (int, per mode: the order its median pole is at), ``index`` (the pole's
        index among its order's oscillatory poles, as ``local``), ``pole`` (continuous,
        rad/s) and ``orders`` (per mode the sorted tuple of orders of its cluster, the orders
        its bootstrap replicates are taken over).
    """
    count = int(stab.mode.max()) if len(stab.mode) else 0
    order = np.empty(count, int)
    index = np.empty(count, int)
    pole = np.empty(count, complex)
    orders = []
    for m in range(count):
        held = np.flatnonzero(stab.mode == m + 1)
        k = held[median_index(stab.damping[held])]
        order[m], index[m], pole[m] = stab.order[k], local[k], stab.pole[k]
        orders.append(tuple(int(n) for n in np.unique(stab.order[held])))
    return {"order": order, "index": index, "pole": pole, "orders": orders}


def model_poles(poles: np.ndarray, z_analysis: np.ndarray, held: np.ndarray,
                dt: float) -> np.ndarray:
    """Discrete poles of the reported model, each mode's first (upper half plane) in mode order.

    The analysis order's poles (``z_analysis``) with the poles of the physical modes they hold
    (``held``: per mode the index among the order's oscillatory poles, -1 for none) replaced by
    the modes' reported ``poles`` (continuous, rad/s). The order's other poles stay in the model:
    they take up what the modes leave (an offset, a split pole's partner, poles fitted to noise),
    so that the residual, and the noise the bootstrap simulates, is the record's noise.
    """
    z = np.exp(np.asarray(poles, complex) * dt)
    z_an = z_analysis[np.isfinite(z_analysis)]
    osc = np.flatnonzero(z_an.imag > 0)
    drop = osc[held[held >= 0]]
    keep = np.ones(len(z_an), bool)
    keep[drop] = False
    keep[[int(np.argmin(np.abs(z_an - z_an[k].conjugate()))) for k in drop]] = False
    rest = z_an[keep]
    return np.concatenate([z, rest[rest.imag > 0], z.conj(), rest[rest.imag <= 0]])


def median_pole_rows(s: np.ndarray) -> np.ndarray:
    """Per row of ``s`` (R, k) the median pole by damping over its finite entries; NaN if none.

    The bootstrap's counterpart of :func:`mode_picks`: a replicate's estimate of a mode is the
    median, by damping ratio, of its poles paired with the mode at each order of the mode's
    cluster (the lower middle one for an even count).
    """
    s = np.asarray(s, complex)
    with np.errstate(invalid="ignore", divide="ignore"):
        d = np.where(np.isfinite(s), -s.real / np.abs(s), np.nan)
    count = np.isfinite(d).sum(axis=1)
    rank = np.argsort(d, axis=1, kind="stable")  # NaN sorts last
    pick = np.take_along_axis(rank, np.maximum(count - 1, 0)[:, None] // 2, axis=1)[:, 0]
    out = s[np.arange(len(s)), pick]
    return np.where(count > 0, out, np.nan + 0j)
