"""Coverage of :func:`bench.identify`'s bootstrap intervals, measured on synthetic records.

Record ``k`` of a scenario is the noise-free signal plus ``sigma`` times the noise model's
colouring of the project's unit draw of realisation ``k``
(:func:`bench.signals.standard_noise` with ``seed``); it is identified at a fixed order with
``uncertainty=replicates`` and bootstrap seed ``seed + 1 + k`` (so no bootstrap stream is a
record's stream). An interval *covers* when it holds the true value of its mode; the coverage
of ``R`` records has the binomial Monte Carlo standard error ``sqrt(c (1 - c) / R)``.

Ambient scenarios (``signal.excitation == "ambient"``): record ``k`` is the benchmark's ambient
record of realisation ``k`` (:func:`bench.signals.ambient_records`: state draws and measurement
noise from ``(seed, k)``), identified with ``excitation="ambient"`` and the scenario's method;
the bootstrap is that of the identified stochastic model.

``python -m bench.coverage`` measures the README's table (about 15 minutes on two cores) and
prints it; ``python -m bench.coverage 2 ambient`` the ambient one (:data:`AMBIENT_SCENARIOS`,
100 records x 40 bootstrap records);
:func:`coverage_table` is the same at any size (the tests use small ones).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .noise import WHITE, NoiseModel
from .signals import Mode, SignalModel


@dataclass(frozen=True)
class Scenario:
    """A signal, its SNR (dB), the records' noise and the bootstrap's noise model."""

    name: str
    signal: SignalModel
    snr_db: float
    noise: NoiseModel = WHITE
    bootstrap_noise: str = "ar"
    order: int = 4
    method: str = "mstd"


def _two_modes(samples: int = 400) -> SignalModel:
    """The Note's two modes (1.0 and 1.2 rad/s, damping 0.02), dt = 0.2 s."""
    return SignalModel((Mode(1.0, 1.0, 0.02), Mode(1.2, 1.2, 0.02)), 0.2, samples)


#: The README's scenarios: two modes, N = 400, order 4.
SCENARIOS = (
    Scenario("white, 10 dB", _two_modes(), 10.0),
    Scenario("white, 20 dB", _two_modes(), 20.0),
    Scenario("AR(1) 0.8, 10 dB", _two_modes(), 10.0, NoiseModel("ar1", 0.8)),
    Scenario("AR(1) 0.8, 10 dB, noise='white'", _two_modes(), 10.0, NoiseModel("ar1", 0.8),
             "white"),
)


#: Ambient scenarios: the Note's two modes under one white force (N = 2000, dt = 0.2 s), by
#: NExT-MSTD (on one channel, SSI-cov's poles are the same: the correlation Hankel matrix is
#: square and symmetric, so its left and right subspaces coincide).
AMBIENT_SCENARIOS = (
    Scenario("ambient, NExT-MSTD, 20 dB", SignalModel(
        (Mode(1.0, 1.0, 0.02), Mode(1.0, 1.2, 0.02)), 0.2, 2000, excitation="ambient"), 20.0),
)


def _records(scenario: Scenario, ks: np.ndarray, replicates: int, seed: int,
             confidence: float) -> np.ndarray:
    """Per record of ``ks``: (covers, half-width, estimate) x (frequency, damping) x mode."""
    import warnings

    from .api import IdentifyWarning, identify
    from .signals import standard_noise

    sig = scenario.signal
    truth = (sig.frequency_hz, sig.damping)
    out = np.full((len(ks), 3, 2, len(sig.modes)), np.nan)
    if sig.is_ambient:
        from .signals import ambient_records

        sigma = sig.noise_sigma(scenario.snr_db)[None]
    else:
        clean = sig.clean()
        sigma = sig.noise_sigma(scenario.snr_db)
    for j, k in enumerate(ks):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", IdentifyWarning)
            if sig.is_ambient:
                y = ambient_records(sig, seed, [k], sigma)[0, 0]
                r = identify(y, dt=sig.dt, order=scenario.order, axis=0, channel_axis=1,
                             excitation="ambient", method=scenario.method,
                             uncertainty=replicates, seed=seed + 1 + int(k),
                             confidence=confidence)
            else:
                e = scenario.noise.colour(standard_noise(seed, [k], sig.samples)[0])
                r = identify(clean + sigma * e, dt=sig.dt, order=scenario.order,
                             uncertainty=replicates, seed=seed + 1 + int(k),
                             confidence=confidence, noise=scenario.bootstrap_noise)
        u = r.uncertainty
        for q, name in enumerate(("frequency", "damping")):
            low, high = u[f"{name}_ci_low"], u[f"{name}_ci_high"]
            est = r.frequency_hz if q == 0 else r.damping
            m = min(len(est), len(sig.modes))
            out[j, 0, q, :m] = (low[:m] <= truth[q][:m]) & (truth[q][:m] <= high[:m])
            out[j, 1, q, :m] = (high[:m] - low[:m]) / 2
            out[j, 2, q, :m] = est[:m]
    return out


def coverage_table(scenarios=SCENARIOS, records: int = 300, replicates: int = 200,
                   seed: int = 2026, confidence: float = 0.95, jobs: int = 1):
    """Measured coverage of the frequency and damping intervals, per scenario and mode.

    Parameters
    ----------
    scenarios : sequence of Scenario
    records : int
        Records per scenario (the Monte Carlo size).
    replicates : int
        Bootstrap records per record (``uncertainty``).
    seed : int
        Seed of the records' noise (record ``k``: realisation ``k``).
    confidence : float
    jobs : int
        Worker processes (joblib, one BLAS thread each); the figures do not depend on it.

    Returns
    -------
    pandas.DataFrame
        One row per (scenario, quantity, mode): ``scenario``, ``quantity`` (frequency_hz or
        damping), ``mode``, ``coverage`` and its Monte Carlo standard error ``coverage_se``,
        ``records`` (those whose mode was found), ``replicates``, ``confidence``,
        ``intervals`` (records with a finite interval; one without counts as a miss), and
        ``width_ratio``: the mean half-width over ``t sqrt(1 + 1/B)`` times the records' own spread of the
        estimate (``t`` the interval's quantile; near 1 when the intervals are as wide as the
        estimator's scatter).
    """
    import pandas as pd
    from joblib import Parallel, delayed
    from scipy.stats import t as student
    from threadpoolctl import threadpool_limits

    rows = []
    chunks = np.array_split(np.arange(records), max(1, min(jobs * 4, records)))
    for sc in scenarios:
        def run(ks, sc=sc):
            with threadpool_limits(1):
                return _records(sc, ks, replicates, seed, confidence)

        if jobs > 1:
            parts = Parallel(n_jobs=jobs)(delayed(run)(ks) for ks in chunks)
        else:
            parts = [run(ks) for ks in chunks]
        res = np.concatenate(parts)
        q_t = float(student.ppf(0.5 + confidence / 2, replicates - 1)) \
            * math.sqrt(1 + 1 / replicates)
        for q, name in enumerate(("frequency_hz", "damping")):
            for m in range(len(sc.signal.modes)):
                hit, half, est = res[:, 0, q, m], res[:, 1, q, m], res[:, 2, q, m]
                ok = np.isfinite(hit)
                n = int(ok.sum())
                c = float(hit[ok].mean()) if n else math.nan
                # a record whose interval is NaN (its mode not followed) counts as a miss, and
                # stays out of the width and the scatter
                fin = ok & np.isfinite(half) & np.isfinite(est)
                spread = float(np.std(est[fin], ddof=1)) if fin.sum() > 1 else math.nan
                rows.append({"scenario": sc.name, "quantity": name, "mode": m + 1,
                             "coverage": c, "coverage_se": math.sqrt(c * (1 - c) / n)
                             if n else math.nan, "records": n, "replicates": replicates,
                             "confidence": confidence, "intervals": int(fin.sum()),
                             "width_ratio": float(np.mean(half[fin])) / (q_t * spread)
                             if fin.sum() > 1 else math.nan})
    return pd.DataFrame(rows)


def markdown(frame) -> str:
    """The README's table: coverage (%) +- its Monte Carlo standard error, per scenario."""
    lines = ["| records | frequency, mode 1 | frequency, mode 2 | damping, mode 1 | "
             "damping, mode 2 | width / scatter (f, d) |", "|---|---|---|---|---|---|"]
    for name, grp in frame.groupby("scenario", sort=False):
        cells = []
        for q in ("frequency_hz", "damping"):
            for m in (1, 2):
                row = grp[(grp.quantity == q) & (grp["mode"] == m)].iloc[0]
                cells.append(f"{100 * row.coverage:.1f} ± {100 * row.coverage_se:.1f} %")
        ratio = [grp[grp.quantity == q].width_ratio.mean() for q in ("frequency_hz", "damping")]
        n, b = int(grp.records.min()), int(grp.replicates.iloc[0])
        lines.append(f"| {name}: {n} x {b} | " + " | ".join(cells)
                     + f" | {ratio[0]:.2f}, {ratio[1]:.2f} |")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover - the README's measurement
    import sys

    jobs = int(sys.argv[1]) if len(sys.argv) > 1 else 2
    ambient = len(sys.argv) > 2 and sys.argv[2] == "ambient"
    table = coverage_table(AMBIENT_SCENARIOS, records=100, replicates=40, jobs=jobs) \
        if ambient else coverage_table(jobs=jobs)
    print(table.to_string(index=False))
    print()
    print(markdown(table))
