"""Regression gate: z-scores of a run's summary statistics against a baseline run's.

For every (snr_db, columns, method, mode) row and each statistic, ``z = (run - baseline) /
sqrt(se_run^2 + se_baseline^2)`` with the Monte Carlo standard errors of ``summary.csv``
(``se_mean_*`` for means, ``se_rms_*`` for RMS errors). When both runs share a seed they share
their noise and the combined error is conservative.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

KEYS = ["snr_db", "columns", "method", "mode"]
CHECKED = {
    "mean_damping": "se_mean_damping",
    "rms_damping": "se_rms_damping",
    "mean_frequency_hz": "se_mean_frequency_hz",
    "rms_frequency_hz": "se_rms_frequency_hz",
}


class Mismatch(ValueError):
    """The two runs are not of the same study grid or signal; ``str()`` says what differs."""


def check_comparable(run_manifest: dict, base_manifest: dict) -> None:
    """Raise :class:`Mismatch` unless the signals and model orders agree."""
    for section, key in (("signal", None), ("estimate", "order")):
        a = run_manifest.get("config", {}).get(section, {})
        b = base_manifest.get("config", {}).get(section, {})
        if key is not None:
            a, b = a.get(key), b.get(key)
        if a != b:
            what = f"{section}.{key}" if key else section
            raise Mismatch(f"config {what} differs: run {a!r}, baseline {b!r}")


def compare(run: pd.DataFrame, baseline: pd.DataFrame, z_max: float = 4.0) -> pd.DataFrame:
    """Long table of z-scores, one row per grid row and statistic, with ``ok = |z| <= z_max``.

    Raises
    ------
    Mismatch
        When the two summaries do not cover the same (snr_db, columns, method, mode) grid.
    """
    for name, frame in (("run", run), ("baseline", baseline)):
        missing = [c for c in KEYS + list(CHECKED) + list(CHECKED.values()) if c not in frame]
        if missing:
            raise Mismatch(f"{name} summary lacks columns {missing}")
    a, b = run.set_index(KEYS), baseline.set_index(KEYS)
    only_a, only_b = a.index.difference(b.index), b.index.difference(a.index)
    if len(only_a) or len(only_b):
        sample = (list(only_a[:3]) or list(only_b[:3]))
        raise Mismatch(
            f"grids differ: {len(only_a)} rows only in the run, {len(only_b)} only in the "
            f"baseline (e.g. (snr_db, columns, method, mode) = {sample[0]})"
        )
    b = b.loc[a.index]
    frames = []
    for stat, se in CHECKED.items():
        x, y = a[stat].to_numpy(float), b[stat].to_numpy(float)
        s = np.hypot(a[se].to_numpy(float), b[se].to_numpy(float))
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(x == y, 0.0, (x - y) / s)
        both_nan = np.isnan(x) & np.isnan(y)
        z = np.where(both_nan, 0.0, np.where(np.isnan(z), np.inf, z))
        frames.append(pd.DataFrame({"statistic": stat, "run": x, "baseline": y, "z": z},
                                   index=a.index).reset_index())
    out = pd.concat(frames, ignore_index=True)
    out["ok"] = np.abs(out["z"]) <= z_max
    return out
