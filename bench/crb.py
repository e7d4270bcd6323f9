"""Cramér–Rao lower bounds for the modal parameters of a sum of damped sinusoids (spec §9).

Every mode contributes four unknowns: amplitude ``A``, phase ``phi`` (true value 0, unknown to
the estimators), decay ``sigma = zeta w`` and damped frequency ``wd = w sqrt(1 - zeta^2)``. With
``t = k dt``, ``E = exp(-sigma t)``, the model is ``s(t) = sum A E sin(wd t + phi)`` and the
Jacobian columns are ``dA = E sin``, ``dphi = A E cos``, ``dsigma = -t A E sin``,
``dwd = t A E cos``. Fisher matrix ``F = J^T J / sigma_noise^2``, covariance ``F^{-1}``, and the
delta method maps (sigma, wd) to the damping ratio and the natural frequency.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .signals import SignalModel


def jacobian(model: SignalModel) -> np.ndarray:
    """Analytic Jacobian of the noise-free samples, shape (samples, 4 * modes).

    Columns per mode, in mode order: amplitude, phase (rad), decay sigma (1/s), damped
    frequency wd (rad/s), all at the true values (phase 0).
    """
    t = np.arange(model.samples) * model.dt
    cols = []
    for mode, w in zip(model.modes, model.omega, strict=True):
        sigma, wd = mode.damping * w, w * np.sqrt(1.0 - mode.damping**2)
        e = np.exp(-sigma * t)
        sn, cs = np.sin(wd * t), np.cos(wd * t)
        a = mode.amplitude
        cols += [e * sn, a * e * cs, -t * a * e * sn, t * a * e * cs]
    return np.column_stack(cols)


def fisher(model: SignalModel, noise_sigma: float) -> np.ndarray:
    """Fisher information of the 4-per-mode parameters under white noise of std ``noise_sigma``."""
    j = jacobian(model)
    return j.T @ j / float(noise_sigma) ** 2


@dataclass(frozen=True)
class Bound:
    """Square roots of the Cramér–Rao bounds, one entry per mode (mode order)."""

    damping: np.ndarray
    frequency_hz: np.ndarray


def _mimo_fisher(model: SignalModel, noise_sigma: np.ndarray) -> tuple[np.ndarray, list]:
    """Fisher matrix of a MIMO record with every channel's amplitude and phase unknown.

    Parameters per mode: decay and damped frequency (shared by all channels), then amplitude
    and phase of each channel where the mode appears; each channel weighted by its noise.
    Returns the matrix and, per mode, the indices of its (decay, damped frequency) entries.
    """
    t = np.arange(model.samples) * model.dt
    w_noise = 1.0 / np.asarray(noise_sigma, dtype=float).ravel()  # per channel
    cols, index = [], []
    n_ch = model.outputs * model.inputs
    for mode, w in zip(model.modes, model.omega, strict=True):
        sigma, wd = mode.damping * w, w * np.sqrt(1.0 - mode.damping**2)
        e = np.exp(-sigma * t)
        sn, cs = np.sin(wd * t), np.cos(wd * t)
        gains = mode.amplitude * model.channel_gains(mode).ravel()
        # rows: channel-major blocks of N samples, each scaled by 1 / noise sigma
        d_sigma = np.concatenate([-t * g * e * sn * wn for g, wn in zip(gains, w_noise, strict=True)])
        d_wd = np.concatenate([t * g * e * cs * wn for g, wn in zip(gains, w_noise, strict=True)])
        index.append((len(cols), len(cols) + 1))
        cols += [d_sigma, d_wd]
        for c in range(n_ch):
            if gains[c] == 0:
                continue
            for wave in (e * sn, gains[c] * e * cs):
                col = np.zeros(n_ch * model.samples)
                col[c * model.samples:(c + 1) * model.samples] = wave * w_noise[c]
                cols.append(col)
    j = np.column_stack(cols)
    return j.T @ j, index


def crb(model: SignalModel, noise_sigma) -> Bound:
    """sqrt(CRB) of each mode's damping ratio and natural frequency (Hz).

    Parameters
    ----------
    model : SignalModel
        The noise-free signal (its modes' true values).
    noise_sigma : float or ndarray
        Standard deviation of the white Gaussian noise, in the units of ``y``; for a MIMO model
        one per channel, shape (outputs, inputs), with every channel's amplitude and phase of
        each mode unknown (decay and damped frequency shared).

    Returns
    -------
    Bound
        ``damping`` (dimensionless) and ``frequency_hz`` (Hz): the smallest standard deviation
        any unbiased estimator can reach, with every mode's four parameters unknown. NaN
        where the Fisher matrix is singular (a parameter is not identifiable, e.g. two
        coincident modes or a mode whose phase advance per sample underflows) or so
        ill-conditioned that the computed variance comes out negative.
    """
    if model.is_mimo:
        f_mat, index = _mimo_fisher(model, noise_sigma)
    else:
        f_mat = fisher(model, float(noise_sigma))
        index = [(4 * i + 2, 4 * i + 3) for i in range(len(model.modes))]
    try:
        cov = np.linalg.inv(f_mat)
    except np.linalg.LinAlgError:  # exactly singular: some parameter is not identifiable
        cov = np.full_like(f_mat, np.nan)
    n = len(model.modes)
    zeta, freq = np.empty(n), np.empty(n)
    for i, (mode, w) in enumerate(zip(model.modes, model.omega, strict=True)):
        sigma, wd = mode.damping * w, w * np.sqrt(1.0 - mode.damping**2)
        block = cov[np.ix_(index[i], index[i])]
        # a negative variance (numerically singular) or an underflowing w**3: NaN, no warning
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            g_zeta = np.array([wd**2 / w**3, -sigma * wd / w**3])
            g_freq = np.array([sigma / w, wd / w]) / (2.0 * np.pi)
            zeta[i] = np.sqrt(g_zeta @ block @ g_zeta)
            freq[i] = np.sqrt(g_freq @ block @ g_freq)
    return Bound(zeta, freq)
