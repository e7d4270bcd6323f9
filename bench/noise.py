"""Noise models: the map from unit white draws to the noise added to the signal.

A model transforms given standard-normal draws ``w`` (time along one axis) into unit-variance
noise ``e``; the signal then receives ``sigma * e``. It draws nothing itself, and because every
model has unit stationary variance, ``sigma^2`` is the noise variance and the SNR definition
``10 log10(mean(y^2) / sigma^2)`` holds for every model.

``white``
    ``e = w``.
``ar1``
    The stationary first-order autoregressive (Gauss–Markov) process::

        e_0 = w_0,    e_j = phi e_{j-1} + sqrt(1 - phi^2) w_j   (j >= 1),   |phi| < 1,

    with ``var(e_j) = 1`` and correlation ``E[e_i e_j] = phi^|i - j|``. For a MIMO record each
    channel is filtered independently along time. The recursion is causal, so the first ``M``
    samples of the noise of a record do not depend on its length.

References
----------
G. E. P. Box, G. M. Jenkins, G. C. Reinsel and G. M. Ljung, *Time Series Analysis: Forecasting
and Control*, 5th ed., Wiley, 2015, ch. 3 (the first-order autoregressive process).

S. J. Prais and C. B. Winsten, "Trend estimators and serial correlation", Cowles Commission
Discussion Paper Statistics No. 383, 1954 (the whitening transformation, first sample kept).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real
from typing import Any

import numpy as np

from .errors import UserError

#: The accepted values of ``NoiseModel.kind``.
KINDS = ("white", "ar1")


class NoiseModelError(UserError, ValueError):
    """A bad ``NoiseModel`` field. ``str()`` names the field and the value.

    ``field`` (``"kind"`` or ``"phi"``), ``value`` and ``rule`` are kept, so a config reader
    can re-raise it under its own field name.
    """

    def __init__(self, field: str, value: Any, rule: str):
        self.field, self.value, self.rule = field, value, rule
        super().__init__(f"NoiseModel.{field} = {value!r}: {rule}")


def _axis(ndim: int, axis: int) -> int:
    """``axis`` as a non-negative index of an ``ndim``-dimensional array (numpy's AxisError)."""
    if not -ndim <= axis < ndim:
        raise np.exceptions.AxisError(axis, ndim)
    return axis % ndim


def _slice(ndim: int, axis: int, index: slice) -> tuple[slice, ...]:
    """An indexing tuple selecting ``index`` along ``axis`` and everything elsewhere."""
    out = [slice(None)] * ndim
    out[axis] = index
    return tuple(out)


@dataclass(frozen=True)
class NoiseModel:
    """Unit-variance Gaussian noise of a given correlation, as a transform of white draws.

    Parameters
    ----------
    kind : {"white", "ar1"}
        ``white``: independent samples. ``ar1``: the stationary AR(1) process of the module
        docstring.
    phi : float
        AR(1) coefficient, the correlation of neighbouring samples (dimensionless), finite
        with ``|phi| < 1``; must be 0 for ``white``.

    Raises
    ------
    NoiseModelError
        (a ``ValueError``) for an unknown kind or a bad ``phi``, naming the field and value.

    Notes
    -----
    With ``s = sqrt(1 - phi^2)``, the colouring map ``e = L w`` of :meth:`colour` (the
    recursion ``e_0 = w_0``, ``e_j = phi e_{j-1} + s w_j``) is lower triangular,
    ``L_i0 = phi^i`` and ``L_ij = s phi^(i-j)`` for ``1 <= j <= i``. Its inverse, the
    whitening map ``W = L^-1`` of :meth:`whiten`, is lower bidiagonal::

        (W x)_0 = x_0,    (W x)_j = (x_j - phi x_{j-1}) / s   (j >= 1).

    The covariance of ``e`` is ``C = L L^T``, with entries ``C_ij = phi^|i-j|``
    (:meth:`correlation`), so ``C^-1 = W^T W``: tridiagonal, with diagonal
    ``(1, 1 + phi^2, ..., 1 + phi^2, 1) / (1 - phi^2)`` and off-diagonal ``-phi / (1 - phi^2)``.
    ``W`` is the Prais–Winsten transformation scaled to unit innovations.

    References
    ----------
    G. E. P. Box, G. M. Jenkins, G. C. Reinsel and G. M. Ljung, *Time Series Analysis:
    Forecasting and Control*, 5th ed., Wiley, 2015, ch. 3.

    S. M. Kay, *Fundamentals of Statistical Signal Processing: Estimation Theory*, Prentice
    Hall, 1993, sec. 3.9 (the bound with coloured Gaussian noise, used in :mod:`bench.crb`).
    """

    kind: str = "white"
    phi: float = 0.0

    def __post_init__(self) -> None:
        """Refuse an unknown kind or a parameter out of range."""
        if not isinstance(self.kind, str) or self.kind not in KINDS:
            raise NoiseModelError("kind", self.kind, f"must be one of {', '.join(KINDS)}")
        if (isinstance(self.phi, bool) or not isinstance(self.phi, Real)
                or not math.isfinite(self.phi) or not abs(self.phi) < 1.0):
            raise NoiseModelError("phi", self.phi, "must be a finite number with |phi| < 1")
        if self.kind == "white" and self.phi != 0.0:
            raise NoiseModelError("phi", self.phi, "must be 0 for kind 'white'")
        object.__setattr__(self, "phi", float(self.phi))

    @property
    def _scale(self) -> float:
        """``sqrt(1 - phi^2)``, the innovation standard deviation of unit-variance AR(1)."""
        return math.sqrt(1.0 - self.phi * self.phi)

    def colour(self, w: np.ndarray, axis: int = -1) -> np.ndarray:
        """The unit-variance noise of unit white draws ``w``, time along ``axis``.

        Parameters
        ----------
        w : ndarray
            Standard-normal draws, any shape; samples along ``axis``.
        axis : int
            The time axis.

        Returns
        -------
        ndarray
            ``w`` itself for ``white``; for ``ar1`` a new float array of the shape of ``w``,
            ``e_0 = w_0``, ``e_j = phi e_{j-1} + sqrt(1 - phi^2) w_j`` along ``axis`` (every
            other index filtered independently).
        """
        if self.kind == "white":
            return w
        w = np.asarray(w, dtype=float)
        axis = _axis(w.ndim, axis)
        e = np.empty_like(w)
        if w.shape[axis] == 0:
            return e
        head, tail = _slice(w.ndim, axis, slice(0, 1)), _slice(w.ndim, axis, slice(1, None))
        e[head] = w[head]
        if w.shape[axis] > 1:
            # e_j = s w_j + phi e_{j-1} from j = 1, the filter state seeded with phi e_0
            from scipy.signal import lfilter  # imported only where AR(1) noise is drawn

            e[tail] = lfilter([self._scale], [1.0, -self.phi], w[tail], axis=axis,
                              zi=self.phi * w[head])[0]
        return e

    def whiten(self, x: np.ndarray, axis: int = -1) -> np.ndarray:
        """The inverse of :meth:`colour`: ``whiten(colour(w)) == w`` to rounding.

        Parameters
        ----------
        x : ndarray
            Any array (noise, or a Jacobian with the samples along ``axis``).
        axis : int
            The time axis.

        Returns
        -------
        ndarray
            ``x`` itself for ``white``; for ``ar1`` a new array, ``(W x)_0 = x_0``,
            ``(W x)_j = (x_j - phi x_{j-1}) / sqrt(1 - phi^2)`` along ``axis``.
        """
        if self.kind == "white":
            return x
        x = np.asarray(x, dtype=float)
        axis = _axis(x.ndim, axis)
        out = np.empty_like(x)
        n = x.shape[axis]
        if n == 0:
            return out
        head = _slice(x.ndim, axis, slice(0, 1))
        out[head] = x[head]
        now, before = _slice(x.ndim, axis, slice(1, None)), _slice(x.ndim, axis, slice(0, n - 1))
        out[now] = (x[now] - self.phi * x[before]) / self._scale
        return out

    def correlation(self, n: int) -> np.ndarray:
        """The ``n x n`` correlation (= covariance) matrix of the noise, ``phi^|i - j|``.

        The identity for ``white``. Meant for tests and documentation: :mod:`bench.crb` uses
        :meth:`whiten` and never forms it.
        """
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
            raise NoiseModelError("correlation(n)", n, "must be an integer >= 0")
        k = np.arange(n)
        return self.phi ** np.abs(k[:, None] - k[None, :])


#: White noise, the default model.
WHITE = NoiseModel()
