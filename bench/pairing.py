"""Pairing estimated poles with the true modes: what every estimator's poles become in the tables.

A thin composition of :mod:`bench.kernels.modal` (continuous poles, a minimum-total-distance
assignment, frequency and damping), the one step between an estimator's discrete poles and the
per-realisation estimates of :class:`bench.units.UnitResult`.
"""

from __future__ import annotations

import numpy as np

from .kernels import assign_to_modes, continuous_poles, frequency_damping


def paired_modes(poles: np.ndarray, dt: float, s_true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frequency (Hz) and damping of each true mode's paired pole.

    Parameters
    ----------
    poles : ndarray, complex, shape (R, m)
        Discrete-time poles of ``R`` records, NaN where none was found.
    dt : float
        Sampling interval (s).
    s_true : ndarray, complex, shape (modes,)
        The true continuous poles (rad/s), one per mode.

    Returns
    -------
    frequency_hz, damping : ndarray, shape (R, modes)
        NaN where a mode has no partner pole (a failure).
    """
    return frequency_damping(assign_to_modes(continuous_poles(poles, dt), s_true))
