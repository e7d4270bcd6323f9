"""One record identified end to end: the stages composed, as :func:`bench.identify` runs them.

A record is ``N`` samples of ``p`` channels (one column per sensor): a free decay or the response
to a single impulse. It is identified jointly, as a single-input, ``p``-output system: one block
Hankel matrix, shared poles, a complex mode shape per mode. The stages, each its own module:
the records (:mod:`.records`), the state-space realization of every order (:mod:`.realization`),
residues and shapes (:mod:`.shapes`), the stabilisation diagram (:mod:`.stabilisation`) and the
bootstrap (:mod:`.bootstrap`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..rules import MAX_COLUMNS
from .bootstrap import record_uncertainty
from .realization import JOINT_METHODS, poles_by_method
from .records import apply_detrend, mean_std
from .reporting import mode_picks, model_poles
from .shapes import fit_order, mac, mode_energy, mpc, normalised_shape
from .stabilisation import (
    MIN_ENERGY,
    MIN_MAC,
    TOL_DAMPING,
    TOL_FREQUENCY,
    Stabilisation,
    absent_notes,
    cluster_energy,
    diagram,
    drop_modes,
    modes_of,
)
from .traps import trap_notes

# ------------------------------------------------------------------ one record, end to end


#: Smallest default column count, and default columns per unit of the (largest) order.
DEFAULT_COLUMNS_MIN, DEFAULT_COLUMNS_PER_ORDER = 800, 20


#: Without detrending, a mean above this fraction of the standard deviation is warned about (a
#: free decay's own mean is a few per cent of it).
OFFSET_RATIO = 0.25
#: ... and only where the fitted modes leave at least this fraction of the standard deviation
#: of the mean unexplained (the mean of a slow mode's decay is its own, and the fit holds it).
UNEXPLAINED_RATIO = 0.1


#: A record does not decay when its last quarter's RMS is at least its first's over this ratio,
#: and a mode's damping is near zero below this: a free decay identified so looks like an
#: ambient or forced record, unless its modes explain it: the fit's residual RMS below
#: ``FLAT_RESIDUAL`` of the record's (a raw ambient record's damped sines leave 0.8 to 0.95 of
#: it, a lightly damped free decay at 10 dB about 0.3).
FLAT_RATIO, NEAR_ZERO_DAMPING, FLAT_RESIDUAL = 1.5, 0.005, 0.5
#: The data pass untouched inside this peak range, else they are scaled by a power of 2.
_PEAK_RANGE = (2.0**-100, 2.0**100)


def default_columns(samples: int, order: int) -> int:
    """The default column count: ``min(N // 2, max(800, 20 * order), 4000)``.

    Half the record (``H1`` square, the usual choice) for records up to 1,600 samples; beyond,
    enough columns for the subspace to average over many samples per direction while the Gram
    matrix stays small enough to decompose in a fraction of a second (a 100,000-sample record at
    order 8 uses 800 columns, not 50,000).
    """
    return int(min(samples // 2, max(DEFAULT_COLUMNS_MIN, DEFAULT_COLUMNS_PER_ORDER * order),
                   MAX_COLUMNS))


@dataclass(frozen=True)
class Settings:
    """How a record is identified (validated by the caller, :func:`bench.identify`)."""

    method: str = "mstd"
    columns: int = 100
    order: int | None = 4  # the analysis order; None: chosen from the diagram
    orders: tuple[int, ...] | None = None
    tol_frequency: float = TOL_FREQUENCY
    tol_damping: float = TOL_DAMPING
    min_mac: float = MIN_MAC
    min_stable: int | None = None
    uncertainty: int = 0
    seed: int = 0
    confidence: float = 0.95
    detrend: str = "none"
    noise: str = "ar"  # the bootstrap's and the bound's noise model: see residual_noise
    # ambient and forced records (bench.identification.operational): the record family, the
    # reference channels, the lag count (correlations) or Markov parameter count, the input
    # channels, how the Markov parameters are estimated and OKID's observer lags
    excitation: str = "impulse"
    references: tuple[int, ...] | None = None
    lags: int | None = None
    inputs: tuple[int, ...] = ()
    markov: str = "okid"
    observer: int | None = None


@dataclass(frozen=True)
class RecordResult:
    """What :func:`identify_record` finds in one record (M modes, p channels).

    Per mode (NaN where a slot is empty): ``poles`` (continuous, rad/s), ``frequency_hz``,
    ``damping``, ``residues`` (complex amplitudes ``c`` of ``y_o = Im(c_o z^t)``, units of y),
    ``shapes`` (unit norm, largest entry real positive), ``mpc``, ``energy``
    (:func:`mode_energy`); ``mac`` (M, M). With a
    stabilisation diagram, ``cluster`` holds per mode its mean and spread over the stable
    orders; with uncertainty, ``uncertainty`` the bootstrap's and the bound's figures.
    """

    order: int
    columns: int
    method: str
    samples: int
    dt: float
    poles: np.ndarray
    frequency_hz: np.ndarray
    damping: np.ndarray
    residues: np.ndarray
    shapes: np.ndarray
    mpc: np.ndarray
    mac: np.ndarray
    energy: np.ndarray
    singular_values: np.ndarray
    rank: int | None
    noise_sigma: np.ndarray
    stabilisation: Stabilisation | None = None
    cluster: dict | None = None
    uncertainty: dict | None = None
    warnings: tuple[str, ...] = ()
    mode_order: np.ndarray | None = None  # per mode, the order its pole is taken at
    #: ambient records: ``frequency_hz`` and ``first`` singular value of the output spectral
    #: density matrix (drawn beside the diagram), and the identified stochastic model
    spectrum: dict | None = None
    #: ambient and forced records: how the impulse-like sequence was made (references, lags,
    #: inputs, Markov estimator, feed-through)
    sequence: dict | None = None


def identify_record(y: np.ndarray, dt: float, settings: Settings, progress=None, *,
                    realise=None, derived: bool = False) -> RecordResult:
    """Identify one record (shape (N, p), finite, real), as the module docstring describes.

    ``progress(stage, done, total)`` is called during long stages (the bootstrap).
    ``realise(y, settings)`` replaces :func:`poles_by_method` (the SSI estimators of ambient
    records); ``derived`` marks ``y`` as a sequence made from the record (correlation
    functions, Markov parameters), where an offset or a flat envelope means nothing.
    """
    y = np.asarray(y, float)
    n_samp, p = y.shape
    notes: list[str] = []
    raw_mean, raw_std = mean_std(y)
    y = apply_detrend(y, settings.detrend)
    peak = float(np.max(np.abs(y))) if y.size else 0.0
    shift = 0
    if peak > 0 and not _PEAK_RANGE[0] <= peak <= _PEAK_RANGE[1]:
        shift = int(np.frexp(peak)[1])  # exact: y * 2^-shift has a peak in [0.5, 1)
        y = np.ldexp(y, -shift)
    unit = 2.0**shift  # finite: bench.identify refuses a peak above 1e300
    top = max(settings.orders) if settings.orders else settings.order
    if peak == 0:
        notes.append("the record is zero everywhere: no mode")
    at, sv, rank = (realise or poles_by_method)(y, settings)
    if rank is not None and rank < top and peak > 0:
        notes.append(f"only {rank} singular value(s) of the Hankel matrix lie above its rounding "
                     f"floor: the data hold at most {rank} pole(s) (a constant, an impulse or "
                     f"too few modes), so orders above {rank} are cut to {rank}")

    stab = stats = picks = None
    if settings.orders:
        stab, local = diagram(at, settings, dt, p, progress)
        # the physical modes are the diagram's, whatever order they are reported at: each is
        # weighed at the diagram's own order, or the order nearest it that holds a pole of it
        fits: dict = {}  # each order's fit, once
        while True:  # drop the modes that do not stand out of the noise, then re-pick
            own, stats = modes_of(stab, local, None)
            weak = cluster_energy(y, at, stab, local, own, dt, fits) < MIN_ENERGY
            if not weak.any():
                break
            stab = drop_modes(stab, np.flatnonzero(weak) + 1)
        held_own = int(np.count_nonzero(stats["index"] >= 0))
        order = own if settings.order is None else settings.order
        if order != own:
            stats = modes_of(stab, local, order)[1]
        if settings.order is None:  # each mode from its own cluster (bench.identification.reporting)
            picks = mode_picks(stab, local)
            own_held = modes_of(stab, local, own)[1]["index"]
            fit = fit_order(y, model_poles(picks["pole"], at(own), own_held, dt), dt)
            stats["index"] = np.arange(len(picks["pole"]))
        else:
            fit = fits.get(order) or fit_order(y, at(order), dt)
        notes += absent_notes(stats, order, own, held_own)
    else:
        order = settings.order
        fit = fit_order(y, at(order), dt)
    s_osc, c_osc, sigma = fit["s"], fit["c"], fit["sigma"]
    if stab is None:
        m_count = top // 2
        pick = np.argsort(np.abs(s_osc), kind="stable")[:m_count]
    else:
        m_count = len(stats["index"])
        pick = stats["index"]
    poles = np.full(m_count, np.nan + 0j)
    resid = np.full((m_count, p), np.nan + 0j)
    for slot, k in enumerate(pick):
        if k >= 0:
            poles[slot], resid[slot] = s_osc[k], c_osc[k]
    with np.errstate(invalid="ignore", divide="ignore"):
        freq, damp = np.abs(poles) / (2 * np.pi), -poles.real / np.abs(poles)
    shapes = normalised_shape(resid) if m_count else np.empty((0, p), complex)
    energy = np.full(m_count, np.nan)
    ok = np.isfinite(poles)
    energy[ok] = mode_energy(poles[ok], resid[ok], sigma, dt, n_samp)
    if settings.detrend == "none" and peak > 0 and not derived and (
            stab is None or settings.order is not None):
        # (a diagram's own choice of order already has room for an offset's pole)
        notes += offset_notes(fit["z"], raw_mean, raw_std, n_samp,
                              np.mean(y - fit["fitted"], axis=0) * unit)
    mode_order = np.full(m_count, order) if picks is None else picks["order"]
    if not derived and peak > 0:
        # the traps are those of a measured free decay, not of a record's correlation
        # functions or Markov parameters
        if m_count:
            notes += trap_notes(y, dt, settings, poles, shapes, mpc(shapes), fit["z"],
                                mode_order, resid, sigma)
        notes += stationary_notes(y, damp, freq, dt, sigma)
    unc = None
    if settings.uncertainty and ok.any():
        unc = record_uncertainty(fit["fitted"], sigma, poles, resid, dt, settings,
                           len(fit["z"]) if picks is None else order, notes, progress, y - fit["fitted"],
                           _bootstrap_orders(picks, settings.method))
    if stats is not None:
        stats = {k: v for k, v in stats.items() if k != "index"}
    with np.errstate(over="ignore"):  # a residue beyond double precision in y's units is inf
        resid, sv, sigma = resid * unit, np.asarray(sv) * unit, sigma * unit
    return RecordResult(
        order=order, columns=settings.columns, method=settings.method, samples=n_samp, dt=dt,
        poles=poles, frequency_hz=freq, damping=damp, residues=resid, shapes=shapes,
        mpc=mpc(shapes) if m_count else np.empty(0),
        mac=mac(shapes) if m_count else np.empty((0, 0)), energy=energy,
        singular_values=sv, rank=rank, noise_sigma=sigma,
        stabilisation=stab, cluster=stats, uncertainty=unc, warnings=tuple(notes),
        mode_order=mode_order)


def _bootstrap_orders(picks, method: str):
    """The orders each mode's bootstrap estimate is the median over (None: the one order).

    Its cluster's orders for ERA and MSTD (every order from one decomposition); for the
    one-channel estimators, where each order costs a full SVD of every record, the mode's own.
    """
    if picks is None:
        return None
    if method in JOINT_METHODS:
        return picks["orders"]
    return [(int(n),) for n in picks["order"]]


def offset_notes(z, mean, std, n_samp, unexplained=None) -> list[str]:
    """Warnings about a constant offset or a slow drift left in the record.

    ``unexplained`` is the mean of the residual of the fit (per channel): a mean large against
    the signal is warned about only where the fitted modes leave a good part of it
    (:data:`UNEXPLAINED_RATIO` of the standard deviation); a free decay of a slow mode has a
    large mean of its own, which detrending would remove and cost the mode.
    """
    out = []
    slow = z[(z.imag == 0) & (z.real > 0)]
    slow = slow[np.abs(np.log(slow)) * n_samp < 1.0]
    if len(slow):
        out.append(f"a real pole at z = {slow[0].real:.6g} (a constant offset, or a drift slower "
                   "than the record) takes one of the order's poles and may cost a mode: raise "
                   "the order by 2 to keep it in the model (a stabilisation diagram does), or "
                   "detrend (mean or linear) to remove it first")
    big = np.abs(mean) > OFFSET_RATIO * std
    if unexplained is not None:
        big &= np.abs(unexplained) > UNEXPLAINED_RATIO * std
    if big.any() and not len(slow):
        o = int(np.argmax(big))
        out.append(f"channel {o + 1}: the mean ({mean[o]:.4g}) is large against the signal "
                   f"(standard deviation {std[o]:.4g}) and the modes found leave "
                   f"{unexplained[o] if unexplained is not None else mean[o]:.4g} of it "
                   "unexplained: an offset the order has no room for; raise the order by 2 "
                   "(the offset then takes a real pole; a stabilisation diagram does it by "
                   "itself), or detrend (mean) if it is a sensor's offset (detrending also "
                   "removes a decay's own mean, which costs a slow mode)")
    return out


def stationary_notes(y: np.ndarray, damping: np.ndarray, frequency_hz: np.ndarray,
                     dt: float, sigma=None) -> list[str]:
    """A warning when a record identified as a free decay looks stationary and a damping is near 0.

    A free decay's envelope falls; a record whose last quarter's RMS is at least its first's
    over :data:`FLAT_RATIO`, identified with a damping ratio below :data:`NEAR_ZERO_DAMPING`,
    is most likely an ambient or forced response, whose damping a free-decay fit does not
    measure (a truly undamped free decay gets the hint too: it says what to do if the record
    is not one). A lightly damped free decay decays little over a short record too, but its
    modes explain it: no warning where the fit's residual (``sigma``, per channel) is below
    :data:`FLAT_RESIDUAL` of the record's RMS.
    """
    n_samp = y.shape[0]
    d = np.asarray(damping, float)
    if n_samp < 64 or not np.isfinite(d).any() or np.nanmin(d) >= NEAR_ZERO_DAMPING:
        return []
    centred = y - y.mean(axis=0)
    quarters = np.array_split(centred, 4)
    first, last = (float(np.sqrt(np.mean(q * q))) for q in (quarters[0], quarters[-1]))
    if first <= 0 or last < first / FLAT_RATIO:
        return []
    if sigma is not None:
        resid = float(np.sqrt(np.sum(np.asarray(sigma, float) ** 2)))
        if resid < FLAT_RESIDUAL * float(np.sqrt(np.sum(np.mean(centred**2, axis=0)))):
            return []
    m = int(np.nanargmin(d))
    return [f"mode {m + 1} ({frequency_hz[m]:.5g} Hz) has damping {d[m]:.3g} while the record "
            f"does not decay (RMS of its last quarter {last / first:.2f} times its first's): "
            "it looks stationary, not a free decay; if it is the response to unmeasured "
            "forces, identify it with --excitation ambient (excitation='ambient'), and if the "
            "force was measured, with --input NAME (inputs=[...])"]
