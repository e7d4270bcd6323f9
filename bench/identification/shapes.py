"""Residues, mode shapes and the modal indicators of one order's poles.

Given the poles ``z_k`` of an order ``n``, each channel is fitted by least squares as
``y_o[t] = sum_k R_ok z_k^t`` (all ``n`` poles, real ones included; the Vandermonde columns are
scaled to a peak of 1, so that no power of a pole outside the unit circle overflows, and reduced
block by block by QR, so that a long record is never held as an ``N x n`` matrix). A mode's
shape is its residue vector over the channels, ``c = 2 i R`` (the signal model
``y_o = Im(c_o z^t)`` of :mod:`bench.crb`), scaled to unit norm with its largest entry real and
positive. The stabilisation diagram compares the cheaper shapes of the realization itself, ``C``
times the eigenvectors of the state matrix, ``C`` the first block row of the observability
matrix (:meth:`bench.identification.realization.StateSpaceModel.poles`).

References
----------
R. S. Pappa, K. B. Elliott and A. Schenk, "Consistent-mode indicator for the eigensystem
realization algorithm", *J. Guidance, Control, and Dynamics* 16(5), 852-858, 1993 (modal phase
collinearity).

R. J. Allemang, "The modal assurance criterion - twenty years of use and abuse", *Sound and
Vibration* 37(8), 14-23, 2003.
"""

from __future__ import annotations

import numpy as np

from ..kernels.modal import continuous_poles

#: Samples per block of the least-squares fits and of the Fisher matrix (bounded memory, and a
#: Ctrl-C is seen between blocks).
BLOCK = 2**14


def _basis(z: np.ndarray, t: np.ndarray, samples: int) -> np.ndarray:
    """Real least-squares basis of the poles at times ``t``.

    Per oscillatory pole (Im z > 0) its columns are ``Re`` and ``Im`` of ``z^(t - t0)``, per real
    pole ``z^(t - t0)``, with ``t0 = 0`` inside the unit circle and ``N - 1`` outside (so every
    column peaks at 1 and none overflows).
    """
    cols = []
    for zk in z:
        if zk.imag < 0:
            continue
        t0 = 0 if abs(zk) <= 1 else samples - 1
        if zk == 0:
            u = (t == 0).astype(complex)
        else:
            u = np.exp((t - t0) * np.log(zk))
        cols += [u.real, u.imag] if zk.imag > 0 else [u.real]
    return np.column_stack(cols) if cols else np.empty((len(t), 0))


def fit_residues(y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares residues of every channel given the discrete poles.

    Parameters
    ----------
    y : ndarray, shape (N, p)
    z : ndarray, complex, shape (n,)
        Poles in conjugate pairs (as the eigenvalues of a real matrix come) and real poles; a
        NaN pole is left out.

    Returns
    -------
    c : ndarray, complex, shape (k, p)
        For each oscillatory pole (``Im z > 0``, in the order of ``z``) the complex amplitude of
        ``y_o[t] = Im(c_o z^t)`` (a damped sine ``|c_o| |z|^t sin(t arg z + arg c_o)``).
    fitted : ndarray, shape (N, p)
        The least-squares fit of all the poles.
    rss : ndarray, shape (p,)
        Residual sum of squares per channel.
    """
    z = np.asarray(z, complex)
    z = z[np.isfinite(z)]
    n_samp, p = y.shape
    pos = z[z.imag > 0]
    width = 2 * len(pos) + int(np.count_nonzero(z.imag == 0))
    if width == 0:
        return np.empty((0, p), complex), np.zeros_like(y), np.sum(y * y, axis=0)
    r = np.zeros((0, width))
    qty = np.zeros((0, p))
    for s in range(0, n_samp, BLOCK):
        t = np.arange(s, min(s + BLOCK, n_samp), dtype=float)
        q, r = np.linalg.qr(np.vstack([r, _basis(z, t, n_samp)]))
        qty = q.T @ np.vstack([qty, y[s:s + len(t)]])
    coef = np.linalg.lstsq(r, qty, rcond=None)[0]
    fitted = np.empty_like(y)
    for s in range(0, n_samp, BLOCK):
        t = np.arange(s, min(s + BLOCK, n_samp), dtype=float)
        fitted[s:s + len(t)] = _basis(z, t, n_samp) @ coef
    resid = y - fitted
    # each oscillatory pole's columns come first in _basis order: map them back to c
    c = np.empty((len(pos), p), complex)
    col = k = 0
    for zk in z:
        if zk.imag < 0:
            continue
        if zk.imag > 0:
            t0 = 0 if abs(zk) <= 1 else n_samp - 1
            a, b = coef[col], coef[col + 1]  # a Re(u) + b Im(u) = Im((b + i a) u)
            with np.errstate(under="ignore"):
                c[k] = (b + 1j * a) * np.exp(-t0 * np.log(zk))
            col, k = col + 2, k + 1
        else:
            col += 1
    return c, fitted, np.sum(resid * resid, axis=0)


def normalised_shape(c: np.ndarray) -> np.ndarray:
    """Unit-norm mode shapes with the largest entry real and positive, per row of ``c``."""
    c = np.atleast_2d(np.asarray(c, complex))
    norm = np.linalg.norm(c, axis=1, keepdims=True)
    ref = np.argmax(np.abs(c), axis=1)[:, None]
    big = np.take_along_axis(c, ref, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = c / norm * (np.abs(big) / big)
        np.put_along_axis(out, ref, np.abs(big) / norm, axis=1)  # real, not real up to rounding
    return out


def mpc(phi: np.ndarray) -> np.ndarray:
    """Modal phase collinearity ``|phi^T phi|^2 / (phi^H phi)^2`` per row (Pappa et al. 1993).

    It is 1 for a real (normal) mode shape, 0 for a circular one; unchanged by any complex scaling.
    """
    phi = np.atleast_2d(phi)
    num = np.abs(np.einsum("ko,ko->k", phi, phi)) ** 2
    den = np.einsum("ko,ko->k", phi.conj(), phi).real ** 2
    with np.errstate(invalid="ignore", divide="ignore"):
        return num / den


def mac(a: np.ndarray, b: np.ndarray | None = None) -> np.ndarray:
    """Modal assurance criterion ``|a_j^H b_k|^2 / ((a_j^H a_j)(b_k^H b_k))`` between rows."""
    a = np.atleast_2d(a)
    b = a if b is None else np.atleast_2d(b)
    num = np.abs(a.conj() @ b.T) ** 2
    den = np.outer(np.einsum("ko,ko->k", a.conj(), a).real, np.einsum("ko,ko->k", b.conj(), b).real)
    with np.errstate(invalid="ignore", divide="ignore"):
        return num / den


def mode_energy(s: np.ndarray, c: np.ndarray, noise_sigma: np.ndarray, dt: float,
                samples: int) -> np.ndarray:
    """Energy of each mode's fitted signal over the noise variance, summed over channels.

    ``sum_o sum_k Im(c_o exp(s k dt))^2 / noise_sigma_o^2``: how many noise variances of the
    record the mode accounts for (a pole pair fitted to white noise alone accounts for a few
    tens at most; see :data:`MIN_ENERGY`).
    """
    out = np.zeros(len(s))
    with np.errstate(divide="ignore"):  # an exact fit: no noise, infinitely many variances
        w2 = 1.0 / np.asarray(noise_sigma, float) ** 2
    for start in range(0, samples, BLOCK):
        t = np.arange(start, min(start + BLOCK, samples)) * dt
        for m in range(len(s)):
            sig = (c[m][None, :] * np.exp(s[m] * t)[:, None]).imag
            # a channel the mode is absent from adds nothing, even with no noise (a dead,
            # all-zero channel: 0 / 0 would make every mode's energy NaN)
            with np.errstate(invalid="ignore"):
                out[m] += np.sum(np.where(sig == 0, 0.0, sig * sig * w2[None, :]))
    return out


def fit_order(y: np.ndarray, z: np.ndarray, dt: float) -> dict:
    """Poles of one order with their residues, fitted signal and noise estimate."""
    z = z[np.isfinite(z)]
    c_osc, fitted, rss = fit_residues(y, z)
    dof = max(y.shape[0] - len(z), 1)
    return {"z": z, "s": continuous_poles(z[z.imag > 0], dt), "c": c_osc, "fitted": fitted,
            "sigma": np.sqrt(rss / dof)}
