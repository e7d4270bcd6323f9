"""The stabilisation diagram: every order's poles classified, the stable ones clustered into modes.

References
----------
E. Reynders, J. Houbrechts and G. De Roeck, "Fully automated (operational) modal analysis",
*Mechanical Systems and Signal Processing* 29, 228-250, 2012 (stabilisation and clustering).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..kernels.modal import continuous_poles
from .shapes import fit_order, mac, mode_energy, normalised_shape

if TYPE_CHECKING:
    from .engine import Settings

# ------------------------------------------------------------------ stabilisation diagram


#: Stability classes of a pole against the previous order, weakest first.
CLASSES = ("new", "frequency", "damping", "shape", "stable")


def classify(f, d, phi, f_prev, d_prev, phi_prev, tol_frequency: float, tol_damping: float,
             min_mac: float) -> tuple[list[str], np.ndarray]:
    """Stability class of each pole of one order against the poles of the previous order.

    The partner of a pole is the previous order's pole nearest in frequency. ``new``: none
    within ``tol_frequency`` (relative); ``frequency``: within it; ``damping``: frequency, and
    damping within ``tol_damping`` relative to the partner's; ``shape``: frequency, and a MAC of
    at least ``min_mac`` with the partner's shape (multi-channel records); ``stable``:
    frequency, damping and (multi-channel) shape. ``phi`` / ``phi_prev`` are (k, p) shapes, or
    None for one channel.

    Returns
    -------
    classes : list of str
    partner : ndarray of int
        Index of each pole's partner in the previous order, -1 for a ``new`` pole.
    """
    out, partner = [], np.full(len(f), -1)
    for j in range(len(f)):
        if len(f_prev) == 0:
            out.append("new")
            continue
        i = int(np.argmin(np.abs(f_prev - f[j])))
        if not abs(f[j] - f_prev[i]) <= tol_frequency * f_prev[i]:
            out.append("new")
            continue
        partner[j] = i
        damp = abs(d[j] - d_prev[i]) <= tol_damping * abs(d_prev[i])
        shape = True if phi is None else mac(phi[j], phi_prev[i])[0, 0] >= min_mac
        out.append("stable" if damp and shape else "damping" if damp
                   else "shape" if phi is not None and shape else "frequency")
    return out, partner


def cluster(orders: np.ndarray, f: np.ndarray, stable: np.ndarray, tol_frequency: float,
            min_stable: int) -> np.ndarray:
    """Group stable poles into physical modes; the 1-based mode of each pole, 0 for none.

    ``stable`` marks the poles that take part: the stable poles and the poles they are stable
    against (a mode's first appearance). Sorted by frequency, they are linked while each is
    within ``tol_frequency`` (relative) of the previous one (single linkage). Within a group
    each order keeps only its pole nearest the group's median frequency. A group is a physical
    mode when it holds poles of at least ``min_stable`` orders; modes are numbered in ascending
    frequency.
    """
    label = np.zeros(len(f), dtype=int)
    idx = np.flatnonzero(stable)
    idx = idx[np.argsort(f[idx], kind="stable")]
    groups, current = [], []
    for k in idx:
        if current and not f[k] - f[current[-1]] <= tol_frequency * f[current[-1]]:
            groups.append(current)
            current = []
        current.append(k)
    if current:
        groups.append(current)
    mode = 0
    for grp in groups:
        grp = np.array(grp)
        centre = np.median(f[grp])
        keep = []
        for o in np.unique(orders[grp]):
            at = grp[orders[grp] == o]
            keep.append(at[np.argmin(np.abs(f[at] - centre))])
        if len(keep) >= min_stable:
            mode += 1
            label[keep] = mode
    return label


def default_min_stable(count: int) -> int:
    """Orders a physical mode must be stable in by default: a third of the diagram's orders.

    At least 3 (all of them when the diagram has fewer than 3 orders after the first).
    """
    return max(min(3, max(count - 1, 1)), -(-count // 3))


#: Default stabilisation tolerances: relative frequency, relative damping, smallest MAC.
TOL_FREQUENCY, TOL_DAMPING, MIN_MAC = 0.01, 0.05, 0.98
#: A physical mode of a stabilisation diagram accounts for at least this many noise variances of
#: the record (:func:`mode_energy`, 17 dB). Stable poles fitted to noise accounted for at most 34
#: (99 % below 25) on white-noise records and beside two to three modes at 20 dB, 200 to 4,000
#: samples, 100 records each; a spurious pole beside a strong mode was once seen at 51.
MIN_ENERGY = 50.0


@dataclass(frozen=True)
class Stabilisation:
    """Every oscillatory pole of every order of a diagram, one entry per pole.

    ``order``, ``frequency_hz``, ``damping``, ``pole`` (continuous, rad/s), ``stability`` (one of
    :data:`CLASSES`) and ``mode`` (1-based physical mode, 0 for none); ``orders`` the diagram's
    orders and ``min_stable`` the stable orders a mode needed.
    """

    orders: tuple[int, ...]
    order: np.ndarray
    frequency_hz: np.ndarray
    damping: np.ndarray
    pole: np.ndarray
    stability: np.ndarray
    mode: np.ndarray
    min_stable: int


def diagram(at, settings: Settings, dt: float, p: int,
             progress=None) -> tuple[Stabilisation, np.ndarray]:
    """The stabilisation diagram of ``settings.orders`` with its physical modes, and pole indices.

    The index of each pole is its index among its order's oscillatory poles.
    """
    orders = settings.orders
    rec = {"order": [], "f": [], "d": [], "s": [], "cls": [], "local": []}
    prev = (np.empty(0), np.empty(0), None)
    member = []  # poles taking part in the clustering: stable ones and their partners
    offset = prev_offset = 0
    for done, n in enumerate(orders):
        if progress is not None:
            progress("orders", done, len(orders))
        z, phi = at(n, True) if p > 1 else (at(n), None)
        osc = np.isfinite(z) & (z.imag > 0)
        s = continuous_poles(z[osc], dt)
        f, d = np.abs(s) / (2 * np.pi), -s.real / np.abs(s)
        ph = normalised_shape(phi[:, osc].T) if p > 1 else None
        cls, partner = classify(f, d, ph, *prev, settings.tol_frequency, settings.tol_damping,
                                settings.min_mac)
        for j, c in enumerate(cls):
            # a physical mode decays: zero or negative damping takes no part
            if c == "stable" and d[j] > 0 and prev[1][partner[j]] > 0:
                member += [offset + j, prev_offset + partner[j]]
        rec["cls"] += cls
        prev_offset, offset = offset, offset + len(s)
        rec["order"] += [n] * len(s)
        rec["f"] += list(f)
        rec["d"] += list(d)
        rec["s"] += list(s)
        rec["local"] += list(range(len(s)))
        prev = (f, d, ph)
    order_arr = np.array(rec["order"], int)
    f_arr = np.array(rec["f"], float)
    min_stable = settings.min_stable or default_min_stable(len(orders))
    taking = np.zeros(len(f_arr), bool)
    taking[member] = True
    label = cluster(order_arr, f_arr, taking, settings.tol_frequency, min_stable)
    stab = Stabilisation(orders=tuple(orders), order=order_arr, frequency_hz=f_arr,
                         damping=np.array(rec["d"], float), pole=np.array(rec["s"], complex),
                         stability=np.array(rec["cls"], dtype=object).astype(str), mode=label,
                         min_stable=min_stable)
    return stab, np.array(rec["local"], int)


def drop_modes(stab: Stabilisation, drop: np.ndarray) -> Stabilisation:
    """``stab`` with the physical modes ``drop`` (1-based) unlabelled and the rest renumbered."""
    from dataclasses import replace

    label = stab.mode.copy()
    label[np.isin(label, drop)] = 0
    keep = np.unique(label[label > 0])
    renum = np.zeros(int(stab.mode.max()) + 1, int)
    renum[keep] = np.arange(1, len(keep) + 1)
    return replace(stab, mode=renum[label])


def modes_of(stab: Stabilisation, local: np.ndarray, order: int | None) -> tuple[int, dict]:
    """The analysis order and each physical mode's figures over the diagram.

    The analysis order is ``order`` when given, else the diagram's own: the lowest order
    holding a pole of every physical mode (of the most modes, if none holds all).
    """
    order_arr, label = stab.order, stab.mode
    count = int(label.max()) if len(label) else 0
    present = [set(order_arr[label == m]) for m in range(1, count + 1)]
    if order is not None:
        pass
    elif count == 0:
        order = max(stab.orders)
    else:
        cover = [sum(n in s for s in present) for n in stab.orders]
        order = next(n for n, k in zip(stab.orders, cover, strict=True) if k == max(cover))
    stats = {"index": np.full(count, -1), "frequency_mean": np.empty(count),
             "frequency_spread": np.empty(count), "damping_mean": np.empty(count),
             "damping_spread": np.empty(count), "orders_stable": np.empty(count, int),
             "first_order": np.empty(count, int)}
    f_arr, d_arr = stab.frequency_hz, stab.damping
    for m in range(count):
        sel = label == m + 1
        at_order = np.flatnonzero(sel & (order_arr == order))
        if len(at_order):
            stats["index"][m] = local[at_order[0]]
        stats["frequency_mean"][m] = f_arr[sel].mean()
        stats["damping_mean"][m] = d_arr[sel].mean()
        stats["frequency_spread"][m] = f_arr[sel].std(ddof=1) if sel.sum() > 1 else np.nan
        stats["damping_spread"][m] = d_arr[sel].std(ddof=1) if sel.sum() > 1 else np.nan
        stats["orders_stable"][m] = int(sel.sum())
        stats["first_order"][m] = int(order_arr[sel].min())
    return order, stats


def cluster_energy(y: np.ndarray, at, stab: Stabilisation, local: np.ndarray, order: int,
                    dt: float, fits: dict | None = None) -> np.ndarray:
    """Each physical mode's :func:`mode_energy`, at ``order`` or the order nearest it holding it.

    A mode without a pole at ``order`` (when no order holds every mode) is weighed at the
    nearest order that has one (the lower of two as near), in that order's fit. ``fits``
    keeps each order's :func:`fit_order` for the next call (a fit of a long record costs most).
    """
    count = int(stab.mode.max()) if len(stab.mode) else 0
    where: dict[int, list[tuple[int, int]]] = {}  # order -> [(mode, its pole's local index)]
    for m in range(count):
        held = np.flatnonzero(stab.mode == m + 1)
        k = held[np.argmin(2 * np.abs(stab.order[held] - order) + (stab.order[held] > order))]
        where.setdefault(int(stab.order[k]), []).append((m, int(local[k])))
    energy = np.zeros(count)
    for n, pairs in where.items():
        fit = fits.get(n) if fits is not None else None
        if fit is None:
            fit = fit_order(y, at(n), dt)
            if fits is not None:
                fits[n] = fit
        modes, idx = (np.array(v) for v in zip(*pairs, strict=True))
        energy[modes] = mode_energy(fit["s"][idx], fit["c"][idx], fit["sigma"], dt, y.shape[0])
    return energy


def absent_notes(stats: dict, order: int, own: int, held_own: int) -> list[str]:
    """A warning naming the physical modes without a pole at the reported ``order``.

    ``own`` is the diagram's own order and ``held_own`` how many modes it holds.
    """
    gone = np.flatnonzero(stats["index"] < 0)
    if not len(gone):
        return []
    total, many = len(stats["index"]), len(gone) > 1
    which = "; ".join(f"{m + 1} at {stats['frequency_mean'][m]:.5g} Hz (stable in "
                      f"{stats['orders_stable'][m]} orders from order {stats['first_order'][m]})"
                      for m in gone)
    if order == own:
        tail = "no order of the diagram holds every mode"
    else:
        tail = (f"order {own}, the diagram's own choice, holds "
                + ("every mode" if held_own == total else f"{held_own} of the {total}"))
    return [f"order {order} holds no pole of physical mode{'s' if many else ''} {which}: "
            f"{'their rows are' if many else 'its row is'} empty (NaN) but for "
            f"{'their' if many else 'its'} mean and spread over the diagram; {tail}"]
