"""The Note's signal model and its noise: the only module that draws random numbers.

Signal (spec §1)::

    y_k = sum_i A_i exp(-zeta_i w_i k dt) sin(sqrt(1 - zeta_i^2) w_i k dt),  k = 0 .. N-1

with ``w_i`` in rad/s (``frequency_unit = "rad/s"``, the formula as printed) or
``w_i = 2 pi f_i`` (``frequency_unit = "Hz"``, the Note's labels). Sample 0 is ``t = 0``.

Noise (spec §2): realisation ``k`` of a study with seed ``seed`` adds
``sigma * default_rng([seed, k]).standard_normal(N)``, the same standard-normal draw at every
SNR and column count (common random numbers) and for every method (paired design), with
``sigma^2 = mean(y^2) / 10^(SNR/10)`` on the noise-free samples used.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Mode:
    """One damped mode: amplitude (units of y), frequency (in the model's unit), damping ratio."""

    amplitude: float
    frequency: float
    damping: float


@dataclass(frozen=True)
class SignalModel:
    """Sum of damped sinusoids sampled at ``k * dt``, ``k = 0 .. samples - 1``.

    Parameters
    ----------
    modes : tuple of Mode
    dt : float
        Sampling interval (s).
    samples : int
        Record length ``N``.
    frequency_unit : {"rad/s", "Hz"}
        Unit of ``Mode.frequency``.
    """

    modes: tuple[Mode, ...]
    dt: float
    samples: int
    frequency_unit: str = "rad/s"

    @property
    def omega(self) -> np.ndarray:
        """Natural angular frequencies (rad/s), mode order."""
        f = np.array([m.frequency for m in self.modes], dtype=float)
        return f * (2.0 * np.pi) if self.frequency_unit == "Hz" else f

    @property
    def damping(self) -> np.ndarray:
        """True damping ratios, mode order."""
        return np.array([m.damping for m in self.modes], dtype=float)

    @property
    def frequency_hz(self) -> np.ndarray:
        """True natural frequencies (Hz), mode order."""
        return self.omega / (2.0 * np.pi)

    @property
    def true_poles(self) -> np.ndarray:
        """Continuous poles ``-zeta w + i w sqrt(1 - zeta^2)`` (rad/s), upper half plane."""
        w, z = self.omega, self.damping
        return -z * w + 1j * w * np.sqrt(1.0 - z**2)

    def clean(self) -> np.ndarray:
        """Noise-free response, shape (samples,)."""
        t = np.arange(self.samples) * self.dt
        y = np.zeros(self.samples)
        for mode, w in zip(self.modes, self.omega, strict=True):
            z = mode.damping
            y += mode.amplitude * np.exp(-z * w * t) * np.sin(np.sqrt(1.0 - z * z) * w * t)
        return y

    def noise_sigma(self, snr_db: float | np.ndarray) -> np.ndarray:
        """Noise standard deviation for the Note's SNR definition (units of y)."""
        y = self.clean()
        return np.sqrt(np.mean(y**2) / 10.0 ** (np.asarray(snr_db, dtype=float) / 10.0))


def standard_noise(seed: int, realisations: Sequence[int] | np.ndarray, samples: int) -> np.ndarray:
    """Unit-variance white Gaussian noise of the given realisations.

    Row ``j`` is ``default_rng([seed, realisations[j]]).standard_normal(samples)``: a function
    of ``(seed, k)`` only, so results never depend on chunking, worker count or order.

    Returns
    -------
    ndarray, shape (len(realisations), samples)
    """
    ks = np.asarray(realisations, dtype=np.int64)
    out = np.empty((ks.size, samples))
    for j, k in enumerate(ks):
        out[j] = np.random.default_rng([seed, int(k)]).standard_normal(samples)
    return out
