"""Per-realisation arrays -> tidy summary and difference tables (spec §7).

Failures (NaN: a mode without a partner pole) are counted in ``failures`` and left out of
every statistic of that (SNR, column count, method, mode); ``used = realisations - failures``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .config import Config
from .sweep import SweepResult

REFERENCE_METHOD = "mstd"


def _mean_rms(x: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean, RMS error about ``truth`` and failure count over the realisation axis (-2)."""
    ok = ~np.isnan(x)
    used = ok.sum(axis=-2)
    with np.errstate(invalid="ignore", divide="ignore"):
        total = np.where(ok, x, 0.0).sum(axis=-2)
        mean = np.where(used > 0, total / used, np.nan)
        sq = np.where(ok, (x - truth) ** 2, 0.0).sum(axis=-2)
        rms = np.where(used > 0, np.sqrt(sq / used), np.nan)
    return mean, rms, x.shape[-2] - used


def summary_table(config: Config, result: SweepResult) -> pd.DataFrame:
    """One row per (snr_db, columns, method, mode), in config order; mode numbered from 1.

    Columns: ``snr_db, columns, method, mode, realisations, failures, mean_damping,
    rms_damping, mean_frequency_hz, rms_frequency_hz`` (RMS about the true value, as the Note).
    """
    sig = config.signal
    mean_d, rms_d, fail = _mean_rms(result.damping, sig.damping)
    mean_f, rms_f, _ = _mean_rms(result.frequency_hz, sig.frequency_hz)
    methods, snrs, cols = config.estimate.methods, config.sweep.snr_db, config.sweep.columns
    n_modes = len(sig.modes)
    # arrays are (method, snr, columns, mode); rows are ordered snr, columns, method, mode
    order = (1, 2, 0, 3)
    idx = np.indices((len(snrs), len(cols), len(methods), n_modes)).reshape(4, -1)
    return pd.DataFrame(
        {
            "snr_db": np.asarray(snrs)[idx[0]],
            "columns": np.asarray(cols)[idx[1]],
            "method": np.asarray(methods)[idx[2]],
            "mode": idx[3] + 1,
            "realisations": config.sweep.realisations,
            "failures": fail.transpose(order).ravel(),
            "mean_damping": mean_d.transpose(order).ravel(),
            "rms_damping": rms_d.transpose(order).ravel(),
            "mean_frequency_hz": mean_f.transpose(order).ravel(),
            "rms_frequency_hz": rms_f.transpose(order).ravel(),
        }
    )


def differences_table(summary: pd.DataFrame, reference: str = REFERENCE_METHOD) -> pd.DataFrame:
    """Method minus ``reference`` for each (snr_db, columns, mode), from the summary table.

    Columns: ``snr_db, columns, mode, method, reference, diff_mean_damping, diff_rms_damping,
    diff_mean_frequency_hz, diff_rms_frequency_hz``. With methods ERA and MSTD this is the
    Note's ERA - MSTD.
    """
    keys = ["snr_db", "columns", "mode"]
    quantities = ["mean_damping", "rms_damping", "mean_frequency_hz", "rms_frequency_hz"]
    ref = summary[summary.method == reference].set_index(keys)[quantities]
    frames = []
    for method in summary.method.unique():
        if method == reference:
            continue
        cur = summary[summary.method == method].set_index(keys)[quantities]
        diff = (cur - ref.loc[cur.index]).add_prefix("diff_").reset_index()
        diff.insert(3, "method", method)
        diff.insert(4, "reference", reference)
        frames.append(diff)
    if not frames:
        return pd.DataFrame(columns=keys + ["method", "reference"] + ["diff_" + q for q in quantities])
    order = {s: i for i, s in enumerate(summary.snr_db.unique())}
    out = pd.concat(frames, ignore_index=True)
    # stable: within an (snr, columns) group rows stay in method order, then mode order
    out = out.sort_values(
        ["snr_db", "columns"],
        key=lambda col: col.map(order) if col.name == "snr_db" else col,
        kind="stable",
    )
    return out.reset_index(drop=True)
