"""The project's benchmark: the fast kernels against the plain loop, as ratios in one run.

Every figure is measured in the same process run, on the same grid and the same noise:

* throughput: the study's grid by the plain loop (one full ``numpy.linalg.svd`` per realisation
  and method, one process), and by the fast kernels on 1 and on 2 workers; estimates per second,
  speed-up against the loop, and the largest difference from the loop's estimates;
* memory: peak resident memory of a one-grid-point run at two realisation counts, each in a
  fresh subprocess (the run keeps only its per-realisation results, so memory should stay flat);
* scaling: time per estimate against the record length N (c = N / 2) and against realisations.

No timing is ever asserted by a test; CI may run ``--quick`` for the code path only.
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable

import numpy as np
import pandas as pd

from .config import Config
from .sweep import run_sweep, start_workers


def _variant(config: Config, algorithm: str, realisations: int | None = None,
             columns: tuple[int, ...] | None = None, snr: tuple[float, ...] | None = None,
             samples: int | None = None) -> Config:
    est = dataclasses.replace(config.estimate, algorithm=algorithm)
    sweep = config.sweep
    sweep = dataclasses.replace(
        sweep,
        realisations=realisations or sweep.realisations,
        columns=columns or sweep.columns,
        snr_db=snr or sweep.snr_db,
    )
    sig = config.signal if samples is None else dataclasses.replace(config.signal, samples=samples)
    return dataclasses.replace(config, estimate=est, sweep=sweep, signal=sig)


def _estimates(cfg: Config) -> int:
    return (len(cfg.estimate.methods) * len(cfg.sweep.snr_db) * len(cfg.sweep.columns)
            * cfg.sweep.realisations)


def _timed(cfg: Config, jobs: int):
    t0 = time.perf_counter()
    res = run_sweep(cfg, jobs=jobs)
    return res, time.perf_counter() - t0


def _max_diff(a: np.ndarray, b: np.ndarray) -> tuple[float, int]:
    """Largest |a - b| where both are finite, and the count of differing NaN patterns."""
    both = ~np.isnan(a) & ~np.isnan(b)
    diff = float(np.abs(a[both] - b[both]).max()) if both.any() else 0.0
    return diff, int((np.isnan(a) != np.isnan(b)).sum())


def warm_up(jobs: int) -> None:
    """Start the worker pool so its start-up is not charged to the first timed run."""
    if jobs > 1:
        start_workers(jobs)


def throughput(config: Config, log: Callable[[str], None], repeats: int = 3) -> list[dict]:
    """Loop (1 process) versus fast (1 and 2 workers) on the config's grid.

    The three variants are timed in turn, ``repeats`` rounds, and each reports the median
    (with the fastest and slowest round): a shared machine's speed drifts by tens of percent
    over minutes, and interleaving exposes every variant to the same drift.
    """
    n = _estimates(config)
    variants = [("loop", 1), ("fast", 1), ("fast", 2)]
    times: dict[tuple[str, int], list[float]] = {v: [] for v in variants}
    results = {}
    warm_up(2)
    for rnd in range(repeats):
        for alg, jobs in variants:
            log(f"round {rnd + 1}/{repeats}: {alg}, {jobs} worker(s), {n} estimates ...")
            res, t = _timed(_variant(config, alg), jobs)
            times[(alg, jobs)].append(t)
            results[(alg, jobs)] = res
    ref = results[("loop", 1)]
    rows = []
    for alg, jobs in variants:
        ts = np.array(times[(alg, jobs)])
        row = {"section": "throughput", "variant": alg, "jobs": jobs,
               "seconds": float(np.median(ts)), "seconds_min": float(ts.min()),
               "seconds_max": float(ts.max()), "repeats": repeats, "estimates": n,
               "samples": config.signal.samples, "realisations": config.sweep.realisations}
        if alg != "loop":
            res = results[(alg, jobs)]
            dd, nan_d = _max_diff(res.damping, ref.damping)
            df, nan_f = _max_diff(res.frequency_hz, ref.frequency_hz)
            row.update(max_abs_diff_damping=dd, max_abs_diff_frequency_hz=df,
                       nan_pattern_differences=nan_d + nan_f)
        rows.append(row)
    return rows


_MEMORY_SCRIPT = """
import json, resource, sys
from bench.config import parse_config
from bench.sweep import run_sweep
doc = json.loads(sys.argv[1])
run_sweep(parse_config(doc), jobs=1)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def memory(config: Config, counts: tuple[int, ...], log: Callable[[str], None]) -> list[dict]:
    """Peak RSS of a one-grid-point fast run per realisation count, each in a fresh process."""
    rows = []
    for r in counts:
        cfg = _variant(config, "fast", realisations=r, columns=(config.sweep.columns[0],),
                       snr=(config.sweep.snr_db[0],))
        doc = cfg.to_dict()
        log(f"memory: {r} realisations at one grid point ...")
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-c", _MEMORY_SCRIPT, json.dumps(doc)],
                             capture_output=True, text=True, check=True)
        rows.append({"section": "memory", "variant": "fast", "jobs": 1,
                     "seconds": time.perf_counter() - t0, "estimates": _estimates(cfg),
                     "samples": cfg.signal.samples, "realisations": r,
                     "peak_rss_mib": int(out.stdout.split()[-1]) / 1024.0})
    return rows


def scaling(config: Config, samples: tuple[int, ...], realisations: tuple[int, ...],
            loop_max_samples: int, log: Callable[[str], None]) -> list[dict]:
    """Time per estimate against N (c = N / 2) and against the realisation count."""
    rows = []
    snr = (config.sweep.snr_db[0],)
    for n in samples:
        for alg in ("loop", "fast"):
            if alg == "loop" and n > loop_max_samples:
                continue
            cfg = _variant(config, alg, realisations=min(config.sweep.realisations, 10),
                           columns=(n // 2,), snr=snr, samples=n)
            log(f"scaling: N={n} {alg} ...")
            _, t = _timed(cfg, 1)
            rows.append({"section": "scaling_samples", "variant": alg, "jobs": 1, "seconds": t,
                         "estimates": _estimates(cfg), "samples": n,
                         "realisations": cfg.sweep.realisations, "columns": n // 2})
    for r in realisations:
        cfg = _variant(config, "fast", realisations=r, columns=(config.sweep.columns[0],),
                       snr=snr)
        log(f"scaling: {r} realisations ...")
        _, t = _timed(cfg, 1)
        rows.append({"section": "scaling_realisations", "variant": "fast", "jobs": 1,
                     "seconds": t, "estimates": _estimates(cfg),
                     "samples": cfg.signal.samples, "realisations": r,
                     "columns": config.sweep.columns[0]})
    return rows


def machine() -> dict[str, str]:
    """What the figures were measured on."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in open("/proc/cpuinfo", encoding="utf-8"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": str(os.cpu_count()), "python": platform.python_version(),
            "numpy": np.__version__, "platform": platform.platform()}


def table(rows: list[dict]) -> pd.DataFrame:
    """Tidy perf table with rates and speed-ups against the loop of the same section."""
    df = pd.DataFrame(rows)
    df["estimates_per_second"] = df["estimates"] / df["seconds"]
    base = df[(df.section == "throughput") & (df.variant == "loop")]
    if len(base):
        df["speedup_vs_loop"] = np.where(df.section == "throughput",
                                         df["estimates_per_second"]
                                         / base["estimates_per_second"].iloc[0], np.nan)
    return df
