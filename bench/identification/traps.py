"""Traps in a record that identification cannot see by itself, each found by a pure function.

Each detector takes arrays (the record, the identified poles, shapes) and returns what it found
or None; :func:`trap_notes` turns the findings into warnings that say what to do. None of them
changes a result.

* :func:`quiet_start`: a quiet pre-trigger segment before the response begins.
* :func:`feed_through`: sample 0 off the modes' fit (a discrete impulse response's direct term
  ``D``).
* :func:`harmonic_pairs`: a mode at an integer multiple of another's frequency.
* :func:`time_skew`: shapes whose phases grow in proportion to frequency (clocks out of step).
* :func:`halves_drift`: a frequency that differs between the first and the second half.
"""

from __future__ import annotations

import numpy as np

#: A pre-trigger segment: the response begins where a sample first exceeds this fraction of
#: its channel's peak, and the samples before it are quiet when their RMS is at most
#: ``QUIET_RMS`` of the peak over at least ``QUIET_MIN`` samples. A decay starting from zero
#: rises smoothly (the RMS of a ramp up to the onset is 0.58 of it, far above 0.3 of it).
QUIET_ONSET, QUIET_RMS, QUIET_MIN = 0.1, 0.03, 10
#: Samples looked at first for the onset (then eight times as many, until it is found).
QUIET_HEAD = 2**14
#: Sample 0 is flagged when it lies this many standard errors off the fit of the modes (and
#: at least this fraction of the peak, so that rounding in a noise-free record is not), and as
#: many times the RMS of the residual over the ``FEED_THROUGH_NEXT`` samples after it: where
#: the order leaves modes out the residual is those modes, largest at the start, and sample 0
#: lies no farther off the fit than its neighbours (a white residual's standard errors would
#: call it a direct term on 42 % of under-fitted multi-mode decays).
FEED_THROUGH_SIGMAS, FEED_THROUGH_REL, FEED_THROUGH_NEXT = 10.0, 1e-6, 16
#: Frequencies within this relative distance of an integer multiple (2 to 4) of another mode's.
HARMONIC_TOL = 0.005
#: Time skew: some mode's MPC below this, phases of at least ``SKEW_PHASE`` (deg) and a linear
#: fit in frequency explaining at least ``SKEW_R2`` of the phases over at least two modes.
SKEW_MPC, SKEW_PHASE, SKEW_R2 = 0.9, 5.0, 0.9
#: Drift: the halves' frequencies differ by more than this (relative) and by more than
#: ``DRIFT_SIGMAS`` times the noise's standard deviation of the difference (the estimators run at
#: one to three times the bound, so 10 of it is beyond their spread).
DRIFT_REL, DRIFT_SIGMAS = 0.005, 10.0
#: ... for modes holding at least this many noise variances in each half (by the identified
#: model): below it estimators leave the bound's regime (a noise pole is taken for the mode).
DRIFT_ENERGY = 200.0


def quiet_start(y: np.ndarray) -> tuple[int, int] | None:
    """A quiet segment at the start of ``y`` (N, p): ``(quiet, begin)`` or None.

    ``quiet`` samples lie before the first sample above :data:`QUIET_ONSET` of its channel's
    peak and are quiet (:data:`QUIET_RMS`); ``begin`` is the first sample above four times the
    quiet segment's own level (the first half of it), where the response begins.
    """
    peak = np.max(np.abs(y), axis=0)
    if not (peak > 0).any():
        return None
    head = QUIET_HEAD
    while True:  # the onset is near the start of a record: look at its head first
        e = np.max(np.abs(y[:head, peak > 0]) / peak[peak > 0], axis=1)
        if (e > QUIET_ONSET).any() or head >= len(y):
            break
        head *= 8
    onset = int(np.argmax(e > QUIET_ONSET))
    if onset < QUIET_MIN or np.sqrt(np.mean(e[:onset] ** 2)) > QUIET_RMS:
        return None
    level = np.sqrt(np.mean(e[:max(onset // 2, 1)] ** 2))
    begin = int(np.argmax(e > max(4.0 * level, np.finfo(float).tiny)))
    return onset, min(begin, onset)


def feed_through(y: np.ndarray, z: np.ndarray, samples: int = 4096) -> dict | None:
    """Sample 0 off the modes: the direct term of a discrete impulse response, or None.

    The first ``samples`` samples are fitted by least squares with the poles ``z`` (discrete)
    and an indicator of sample 0, whose coefficient is how far sample 0 lies off the modes.

    Returns
    -------
    dict or None
        ``offset`` (per channel, units of y), ``sigmas`` (per channel, in standard errors) and
        ``channel`` (the largest), where some channel is :data:`FEED_THROUGH_SIGMAS` standard
        errors, as many times the residual's RMS over the next :data:`FEED_THROUGH_NEXT`
        samples, and :data:`FEED_THROUGH_REL` of the peak off.
    """
    from .shapes import _basis

    z = z[np.isfinite(z)]
    n = min(len(y), samples)
    t = np.arange(n, dtype=float)
    a = np.column_stack([_basis(z, t, len(y)), (t == 0).astype(float)])
    if n <= a.shape[1] + 2:
        return None
    coef, *_ = np.linalg.lstsq(a, y[:n], rcond=None)
    resid = y[:n] - a @ coef
    sigma = np.sqrt(np.sum(resid**2, axis=0) / (n - a.shape[1]))
    se = sigma * np.sqrt(np.linalg.pinv(a.T @ a)[-1, -1])
    d = coef[-1]
    peak = np.max(np.abs(y), axis=0)
    near = np.sqrt(np.mean(resid[1:1 + FEED_THROUGH_NEXT] ** 2, axis=0))
    with np.errstate(divide="ignore", invalid="ignore"):
        sig = np.where(se > 0, np.abs(d) / se, np.inf)
        big = (sig > FEED_THROUGH_SIGMAS) & (np.abs(d) > FEED_THROUGH_REL * peak) & (
            np.abs(d) > FEED_THROUGH_SIGMAS * near)
    if not big.any():
        return None
    return {"offset": d, "sigmas": sig, "channel": int(np.argmax(np.where(big, sig, -1)))}


def harmonic_pairs(poles: np.ndarray, tol: float = HARMONIC_TOL) -> list[tuple]:
    """Pairs ``(i, j, k, ratio, decay_ratio)``: mode j's frequency ``k`` (2 to 4) times mode i's.

    ``ratio`` is ``f_j / f_i`` and ``decay_ratio`` the ratio of their decay rates (a harmonic
    of a decaying mode decays ``k`` times as fast: the same damping ratio).
    """
    s = np.asarray(poles, complex)
    out = []
    for i in range(len(s)):
        for j in range(len(s)):
            if i == j or not (np.isfinite(s[i]) and np.isfinite(s[j])):
                continue
            ratio = abs(s[j]) / abs(s[i])
            k = int(round(ratio))
            if 2 <= k <= 4 and abs(ratio / k - 1.0) <= tol:
                out.append((i, j, k, ratio, s[j].real / s[i].real if s[i].real else np.nan))
    return out


def time_skew(shapes: np.ndarray, frequency_hz: np.ndarray, mpc: np.ndarray) -> dict | None:
    """Channel delays that explain low-MPC shapes: phases linear in frequency, or None.

    A channel late by ``tau`` sees every mode's shape entry turned by ``2 pi f tau``. With the
    reference the channel largest in every mode, each channel's phase in each mode (modulo 180
    degrees: a real shape's entries are in phase or opposed) is fitted by ``2 pi f tau`` through
    the origin over the modes.

    Returns
    -------
    dict or None
        ``tau`` (s, per channel, relative to ``reference``), ``reference``, ``r2`` (the share of
        the phases the fit explains) and ``mpc`` (the lowest), where :data:`SKEW_MPC`,
        :data:`SKEW_PHASE` and :data:`SKEW_R2` all hold.
    """
    ok = np.isfinite(frequency_hz) & np.isfinite(shapes).all(axis=1)
    phi, f = shapes[ok], frequency_hz[ok]
    if phi.shape[0] < 2 or phi.shape[1] < 2 or not (mpc[ok] < SKEW_MPC).any():
        return None
    ref = int(np.argmax(np.min(np.abs(phi), axis=0)))
    with np.errstate(invalid="ignore", divide="ignore"):
        theta = 0.5 * np.angle((phi / phi[:, ref:ref + 1]) ** 2)  # modulo pi, in (-pi/2, pi/2]
    w = 2 * np.pi * f
    tau = -(w @ theta) / (w @ w)  # late by tau: the entry turns by -w tau
    resid = theta + np.outer(w, tau)
    total = np.sum(theta**2)
    if not total > 0 or np.max(np.abs(np.degrees(theta))) < SKEW_PHASE:
        return None
    r2 = 1.0 - np.sum(resid**2) / total
    if r2 < SKEW_R2:
        return None
    return {"tau": tau, "reference": ref, "r2": float(r2), "mpc": float(np.min(mpc[ok]))}


def halves_drift(f_full: np.ndarray, f_first: np.ndarray, f_second: np.ndarray,
                 scale: np.ndarray) -> np.ndarray:
    """Per mode whether its frequency differs between the halves, relatively and by noise.

    The difference must exceed :data:`DRIFT_REL` of the frequency and :data:`DRIFT_SIGMAS`
    times ``scale``, the standard deviation the noise alone gives the difference (the halves'
    Cramér–Rao bounds combined): a faded mode in a noisy second half is not a drift.
    """
    diff = np.abs(f_second - f_first)
    with np.errstate(invalid="ignore", over="ignore"):
        return (diff > DRIFT_REL * f_full) & (diff > DRIFT_SIGMAS * scale)


def halves_scale(poles: np.ndarray, residues: np.ndarray, sigma: np.ndarray, dt: float,
                 half: int) -> np.ndarray:
    """The noise's standard deviation of the halves' frequency difference (Hz), per mode.

    Infinite for a mode holding fewer than :data:`DRIFT_ENERGY` noise variances in a half.
    """
    from ..crb import residue_crb
    from .shapes import mode_energy

    first = residue_crb(poles, residues, sigma, dt, half)[1]
    later = residues * np.exp(poles * dt * half)[:, None]
    second = residue_crb(poles, later, sigma, dt, half)[1]
    weak = np.minimum(mode_energy(poles, residues, sigma, dt, half),
                      mode_energy(poles, later, sigma, dt, half)) < DRIFT_ENERGY
    return np.where(weak, np.inf, np.sqrt(first**2 + second**2))


def half_frequencies(y: np.ndarray, dt: float, settings, poles: np.ndarray,
                     orders: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each mode's frequency (Hz) identified in the first and in the second half of ``y``.

    Each half is identified with the settings' method at each mode's order (one decomposition
    per half, at most the settings' columns and half the half); a half's pole counts for a mode
    when it is the nearest and within 5 % of its frequency with a damping ratio within a factor
    2 of its damping (NaN otherwise: the mode has faded, or the half does not hold it).
    """
    from dataclasses import replace

    from ..kernels import continuous_poles
    from .realization import poles_by_method

    n = len(y) // 2
    out = []
    w0 = np.abs(poles)
    d0 = -poles.real / w0
    for part in (y[:n], y[n:2 * n]):
        cols = int(max(min(settings.columns, len(part) // 2), 2))
        top = int(max(orders))
        if len(part) < top + top + 2 or cols < top:
            out.append(np.full(len(poles), np.nan))
            continue
        at, _, _ = poles_by_method(part, replace(settings, columns=cols, orders=None,
                                                  order=top))
        f = np.full(len(poles), np.nan)
        for m, (s0, n_m) in enumerate(zip(poles, orders, strict=True)):
            z = at(int(n_m))
            z = z[np.isfinite(z) & (z.imag > 0)]
            if not len(z) or not np.isfinite(s0):
                continue
            s = continuous_poles(z, dt)
            k = int(np.argmin(np.abs(np.abs(s) - w0[m])))
            d = -s[k].real / abs(s[k])
            if abs(abs(s[k]) - w0[m]) <= 0.05 * w0[m] and d0[m] / 2 <= d <= 2 * d0[m]:
                f[m] = abs(s[k]) / (2 * np.pi)
        out.append(f)
    return out[0], out[1]


def trap_notes(y: np.ndarray, dt: float, settings, poles: np.ndarray, shapes: np.ndarray,
               mpc: np.ndarray, z_model: np.ndarray, orders: np.ndarray, residues: np.ndarray,
               sigma: np.ndarray) -> list[str]:
    """The warnings of the detectors above for one identified record (in y's scaled units).

    ``poles`` (continuous, rad/s), ``shapes``, ``mpc`` and ``residues`` per mode, ``z_model``
    the discrete poles of the fitted model, ``orders`` the order each mode was taken at,
    ``sigma`` the residual's noise level per channel.
    """
    channels = y.shape[1]
    notes = []
    q = quiet_start(y)
    if q is not None:
        onset, begin = q
        notes.append(f"the record is quiet for its first {onset} samples (below "
                     f"{QUIET_ONSET:g} of its peak, RMS at most {QUIET_RMS:g} of it) before the "
                     f"response begins near sample {begin} (t = {begin * dt:.6g} s from the first "
                     "sample): a pre-trigger segment holds no mode and hides the start of the "
                     f"decay; cut it (--start {begin}, counted from the first sample identified: "
                     f"add any --start given; y[{begin}:] in Python) and identify again")
    ft = feed_through(y, z_model) if len(z_model) else None
    if ft is not None:
        o = ft["channel"]
        where = f" of channel {o + 1}" if channels > 1 else ""
        notes.append(f"sample 0{where} lies {ft['sigmas'][o]:.3g} standard errors off the fit of "
                     "the modes to the rest of the record: likely the direct (feed-through) term "
                     "D of a discrete impulse response (acceleration output, or a filter's direct "
                     "path), or an excitation still acting (the end of an impact), which no mode "
                     "describes and which biases the fit; drop it (--start 1, or one more than "
                     "the --start given; y[1:] in Python)")
    for i, j, k, ratio, decay in harmonic_pairs(poles):
        f_i, f_j = abs(poles[i]) / (2 * np.pi), abs(poles[j]) / (2 * np.pi)
        notes.append(f"mode {j + 1} ({f_j:.5g} Hz) is {ratio:.4f} times mode {i + 1} "
                     f"({f_i:.5g} Hz) and decays {decay:.3g} times as fast (a harmonic decays "
                     f"{k} times as fast): it may be a harmonic of mode {i + 1} (a nonlinear "
                     "response, clipping or a sensor's distortion) rather than a mode; check that "
                     "its shape is unlike any other mode's and that it is still there where the "
                     "response is small (a later span, --start), and leave it out if not")
    if channels > 1:
        sk = time_skew(shapes, np.abs(poles) / (2 * np.pi), mpc)
        if sk is not None:
            worst = int(np.argmax(np.abs(sk["tau"])))
            tau = sk["tau"][worst]
            notes.append(f"the shapes' phases grow in proportion to frequency across the modes "
                         f"(MPC as low as {sk['mpc']:.2f}; a delay per channel explains "
                         f"{100 * sk['r2']:.0f} % of the phases): the signature of a time skew "
                         f"between channels, channel {worst + 1} about {tau / dt:+.2f} samples "
                         f"({tau:+.3g} s) late against channel {sk['reference'] + 1}; align the "
                         "channels' clocks (shift the channel by that delay) and identify again "
                         "before reading the shapes or MPC")
    ok = np.isfinite(poles)
    if ok.any() and len(y) >= 400:
        f_full = np.abs(poles) / (2 * np.pi)
        first, second = half_frequencies(y, dt, settings, np.where(ok, poles, np.nan),
                                         np.where(ok, orders, 2))
        scale = np.zeros(len(poles))
        # the bound only where the difference is large at all (a drift is rare; the bound of
        # half a long multi-channel record costs seconds), each such mode on its own
        for m in np.flatnonzero(halves_drift(f_full, first, second, scale) & ok):
            with np.errstate(all="ignore"):
                scale[m] = halves_scale(poles[m:m + 1], residues[m:m + 1], sigma, dt,
                                        len(y) // 2)[0]
        for m in np.flatnonzero(halves_drift(f_full, first, second, np.nan_to_num(scale,
                                                                                  nan=np.inf))):
            notes.append(f"mode {m + 1}'s frequency moves from {first[m]:.5g} Hz in the first "
                         f"half of the record to {second[m]:.5g} Hz in the second "
                         f"({100 * (second[m] / first[m] - 1):+.2g} %): an amplitude-dependent "
                         "(nonlinear) or time-varying structure, which one linear model does not "
                         "describe, so its figures and intervals hold for neither half; identify "
                         "the halves or shorter spans on their own (--stop, --start)")
    return notes
