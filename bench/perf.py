"""The project's benchmark: the fast kernels against the plain loop, as ratios in one run.

Every figure is measured in the same process run, on the same grid and the same noise:

* throughput: the study's grid by the plain loop (one full ``numpy.linalg.svd`` per realisation
  and method, one process), and by the fast kernels on 1 and on 2 workers; estimates per second,
  speed-up against the loop (per round, too), and the largest difference from the loop's
  estimates; and a control, two independent one-process fast runs at once, for what the machine
  gives two simultaneous workers;
* memory: peak resident memory of a one-grid-point run at two realisation counts, each in a
  fresh subprocess (the run keeps only its per-realisation results, so memory should stay flat);
* scaling: time per estimate against the record length N (c = N / 2) and against realisations;
* ambient: the output-only path (simulation, correlations, NExT and SSI) batched against a
  plain per-record loop, and the installed OMA peers' speed beside ours (:func:`ambient`).

No timing is ever asserted by a test; CI may run ``--quick`` for the code path only.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
from joblib import Parallel, delayed

from .config import Config
from .errors import UserError
from .files import claim_directory
from .store import nullable_integers
from .sweep import plan, run_sweep, start_workers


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


def _sampled(cfg: Config, jobs: int, min_seconds: float,
             clock: Callable[[], float] = time.perf_counter):
    """The whole study run back to back until ``min_seconds`` have passed (at least once).

    Returns the last run's result, the mean seconds per run and the number of runs. This
    machine's speed swings by +-15 % from one second to the next; a sample of 10 s or more
    averages those swings as the plain loop's single 30 s run does.
    """
    t0 = clock()
    runs = 0
    while True:
        res = run_sweep(cfg, jobs=jobs)
        runs += 1
        elapsed = clock() - t0
        if elapsed >= min_seconds:
            return res, elapsed / runs, runs


def _costliest_unit(config: Config) -> Config:
    """The study cut to its costliest work unit (fast): one column count, one chunk, every SNR.

    Its arrays are as large as any a run of the study makes, so running it warms a process
    up (imports, and glibc's allocator adapting its thresholds to them on first use).
    """
    first = plan(config)[0]
    return _variant(config, "fast", realisations=first.stop - first.start,
                    columns=(first.columns,))


def _max_diff(a: np.ndarray, b: np.ndarray) -> tuple[float, int]:
    """Largest |a - b| where both are finite, and the count of differing NaN patterns."""
    both = ~np.isnan(a) & ~np.isnan(b)
    diff = float(np.abs(a[both] - b[both]).max()) if both.any() else 0.0
    return diff, int((np.isnan(a) != np.isnan(b)).sum())


def _warm_worker(config: Config) -> int:
    """Run one unit (imports, first allocations) and hold the worker for a moment.

    Holding it sends the next warm-up task to another worker.
    """
    run_sweep(config, jobs=1)
    time.sleep(0.2)
    return os.getpid()


def warm_up(config: Config, jobs: int) -> set[int]:
    """Start the worker pool and run one work unit in each worker.

    So that neither the pool's start-up nor a worker's first imports and allocations are
    charged to the first timed run (the one-process variants run in a process that has
    already done both).

    Returns
    -------
    set of int
        Process ids of the workers warmed (empty for one job).
    """
    if jobs <= 1:
        return set()
    start_workers(jobs)
    unit = _costliest_unit(config)
    return set(Parallel(n_jobs=jobs)(delayed(_warm_worker)(unit) for _ in range(jobs)))


_INDEPENDENT_SCRIPT = """
import json, sys, time
from bench.config import parse_config
from bench.sweep import run_sweep
cfg, warm = (parse_config(json.loads(a)) for a in sys.argv[1:3])
runs = int(sys.argv[3])
run_sweep(warm, jobs=1)
print("ready", flush=True)
sys.stdin.readline()  # the common start
t0 = time.perf_counter()
for _ in range(runs):
    run_sweep(cfg, jobs=1)
print((time.perf_counter() - t0) / runs)
"""


def _independent(cfg: Config, copies: int, runs: int) -> float:
    """Seconds per study when ``copies`` independent one-process fast runs share the machine.

    Each copy is its own Python process (no joblib, nothing shared), warms up on the
    costliest unit, waits for the common start (given once every copy is ready) and then
    runs the study ``runs`` times.
    ``one-process time / this`` is the machine's capacity for ``copies`` simultaneous
    workers, the ceiling for the speed-up of ``copies`` workers over one.
    """
    warm = _costliest_unit(cfg)
    procs = [subprocess.Popen([sys.executable, "-c", _INDEPENDENT_SCRIPT,
                               json.dumps(cfg.to_dict()), json.dumps(warm.to_dict()), str(runs)],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
             for _ in range(copies)]
    for p in procs:  # after its imports and the warm-up unit
        p.stdout.readline()
    for p in procs:
        p.stdin.write("go\n")
        p.stdin.flush()
    per_run = []
    for p in procs:
        out, _ = p.communicate()
        if p.returncode:
            raise RuntimeError("an independent benchmark process failed")
        per_run.append(float(out.split()[-1]))
    return float(np.mean(per_run)) / copies


def throughput(config: Config, log: Callable[[str], None], repeats: int = 3,
               min_seconds: float = 10.0) -> list[dict]:
    """Loop (1 process) versus fast (1 and 2 workers) on the config's grid.

    The variants are timed in turn, ``repeats`` rounds; in each round a variant runs
    the whole study back to back for at least ``min_seconds`` (see :func:`_sampled`) and
    its time is the mean per run. A shared machine's speed also drifts by tens of percent
    over minutes, so besides each variant's median time (with its fastest and slowest round)
    every round gives its own ratios, loop / fast and fast 1 worker / fast 2 workers: one
    ``rounds`` row per round and variant, and the median and range of those ratios on the
    ``throughput`` rows. A fourth variant, ``independent`` (jobs 2), times two independent
    one-process fast runs at once (:func:`_independent`): what this machine gives two
    simultaneous workers at that moment, against which the two-worker scaling is read.
    """
    n = _estimates(config)
    variants = [("loop", 1), ("fast", 1), ("fast", 2), ("independent", 2)]
    times: dict[tuple[str, int], list[float]] = {v: [] for v in variants}
    runs: dict[tuple[str, int], list[int]] = {v: [] for v in variants}
    results = {}
    warm_up(config, 2)
    for rnd in range(repeats):
        for alg, jobs in variants:
            log(f"round {rnd + 1}/{repeats}: {alg}, {jobs} worker(s), {n} estimates ...")
            if alg == "independent":  # as many runs per copy as the one-worker sample made
                k = runs[("fast", 1)][-1]
                t = _independent(_variant(config, "fast"), jobs, k)
            else:
                res, t, k = _sampled(_variant(config, alg), jobs, min_seconds)
                results[(alg, jobs)] = res
            times[(alg, jobs)].append(t)
            runs[(alg, jobs)].append(k)
    ref = results[("loop", 1)]
    loop_t, one_t = np.array(times[("loop", 1)]), np.array(times[("fast", 1)])
    rows, per_round = [], []
    for alg, jobs in variants:
        ts = np.array(times[(alg, jobs)])
        ratio, scale = loop_t / ts, one_t / ts
        row = {"section": "throughput", "variant": alg, "jobs": jobs,
               "seconds": float(np.median(ts)), "seconds_min": float(ts.min()),
               "seconds_max": float(ts.max()), "repeats": repeats, "estimates": n,
               "samples": config.signal.samples, "realisations": config.sweep.realisations,
               "round_speedup_median": float(np.median(ratio)),
               "round_speedup_min": float(ratio.min()), "round_speedup_max": float(ratio.max())}
        if alg != "loop" and jobs > 1:
            row.update(round_vs_one_worker_median=float(np.median(scale)),
                       round_vs_one_worker_min=float(scale.min()),
                       round_vs_one_worker_max=float(scale.max()))
        if alg == "fast":
            res = results[(alg, jobs)]
            dd, nan_d = _max_diff(res.damping, ref.damping)
            df, nan_f = _max_diff(res.frequency_hz, ref.frequency_hz)
            row.update(max_abs_diff_damping=dd, max_abs_diff_frequency_hz=df,
                       nan_pattern_differences=nan_d + nan_f)
        rows.append(row)
        per_round += [{"section": "rounds", "variant": alg, "jobs": jobs, "round": k + 1,
                       "seconds": float(ts[k]), "runs": runs[(alg, jobs)][k], "estimates": n,
                       "samples": config.signal.samples,
                       "realisations": config.sweep.realisations,
                       "round_speedup": float(ratio[k]),
                       "round_vs_one_worker": float(scale[k]) if alg != "loop" else np.nan}
                      for k in range(repeats)]
    return rows + per_round


#: Python source of ``_peak_kib()`` for the measuring child processes: the peak resident memory
#: of the process's own address space (``VmHWM``). ``getrusage``'s ``ru_maxrss`` would not do:
#: Linux carries it over from the parent across fork and exec, so a child of a large parent
#: reports at least the parent's size.
_PEAK = """
def _peak_kib():
    try:
        with open("/proc/self/status") as f:
            return int(next(l for l in f if l.startswith("VmHWM:")).split()[1])
    except (OSError, StopIteration):  # not Linux: the best available, an upper bound
        import resource
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
"""

_MEMORY_SCRIPT = _PEAK + """
import json, sys
from bench.config import parse_config
from bench.sweep import run_sweep
doc = json.loads(sys.argv[1])
run_sweep(parse_config(doc), jobs=1)
print(_peak_kib())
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
            _, t, _ = _sampled(cfg, 1, 0.0)  # one run
            rows.append({"section": "scaling_samples", "variant": alg, "jobs": 1, "seconds": t,
                         "estimates": _estimates(cfg), "samples": n,
                         "realisations": cfg.sweep.realisations, "columns": n // 2})
    for r in realisations:
        cfg = _variant(config, "fast", realisations=r, columns=(config.sweep.columns[0],),
                       snr=snr)
        log(f"scaling: {r} realisations ...")
        _, t, _ = _sampled(cfg, 1, 0.0)  # one run
        rows.append({"section": "scaling_realisations", "variant": "fast", "jobs": 1,
                     "seconds": t, "estimates": _estimates(cfg),
                     "samples": cfg.signal.samples, "realisations": r,
                     "columns": config.sweep.columns[0]})
    return rows


def _child_seconds(args: list[str], repeats: int) -> list[float]:
    """Wall seconds of ``repeats`` runs of a fresh Python process with ``args``."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, *args], check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return times


def process(config: Config, loop_seconds: float, repeats: int, jobs: int,
            log: Callable[[str], None]) -> list[dict]:
    """The whole ``mstd-bench run`` command, as a user waits for it, against the plain loop.

    Each repeat runs the command in a fresh process into a new directory (imports, worker
    start-up, the sweep, the tables and the figures); ``speedup_vs_loop`` is the plain loop's
    time on the same grid (estimates only, from :func:`throughput`) over the command's.
    """
    import tempfile

    import tomli_w

    rows = []
    for k in range(repeats):
        log(f"whole process {k + 1}/{repeats}: mstd-bench run {config.name} --jobs {jobs} ...")
        with tempfile.TemporaryDirectory(prefix="mstd-bench-perf-run-") as tmp:
            path = Path(tmp) / f"{config.name}.toml"  # the grid the loop was timed on
            path.write_text(tomli_w.dumps(config.to_dict()), encoding="utf-8")
            sec = _child_seconds(["-m", "bench", "run", str(path), "--out", f"{tmp}/run",
                                  "--quiet", "--jobs", str(jobs)], 1)[0]
        rows.append({"section": "process", "variant": "run", "jobs": jobs, "round": k + 1,
                     "seconds": sec, "loop_seconds": loop_seconds,
                     "process_speedup_vs_loop": loop_seconds / sec})
    return rows


def startup(repeats: int, log: Callable[[str], None]) -> list[dict]:
    """``mstd-bench --help`` and ``--version`` against the bare interpreter's start."""
    log("start-up ...")
    bare = float(np.median(_child_seconds(["-c", "pass"], repeats)))
    rows = []
    for what in ("--help", "--version"):
        sec = float(np.median(_child_seconds(["-m", "bench", what], repeats)))
        rows.append({"section": "startup", "variant": what, "jobs": 1, "seconds": sec,
                     "interpreter_seconds": bare, "beyond_interpreter_seconds": sec - bare,
                     "repeats": repeats})
    return rows


def studies(configs: dict[str, Config], log: Callable[[str], None],
            quick: bool = False) -> list[dict]:
    """Whole studies on the fast paths against their batched-LAPACK paths (``svd``).

    One worker, one run each: the estimators beyond the Fig. 1 path and MIMO.
    """
    rows = []
    for name, cfg in configs.items():
        if quick:  # the code path only: three column counts, a few realisations
            cols = cfg.sweep.columns
            cfg = _variant(cfg, cfg.estimate.algorithm, realisations=min(cfg.sweep.realisations, 4),
                           columns=(cols[0], cols[len(cols) // 2], cols[-1]))
        times = {}
        for alg in ("svd", "fast"):
            log(f"study {name}: {alg} ...")
            res, times[alg], _ = _sampled(_variant(cfg, alg), 1, 0.0)
            if alg == "svd":
                ref = res
        dd, nan_d = _max_diff(res.damping, ref.damping)
        for alg, sec in times.items():
            rows.append({"section": "studies", "variant": alg, "study": name, "jobs": 1,
                         "seconds": sec, "estimates": _estimates(cfg),
                         "samples": cfg.signal.samples, "realisations": cfg.sweep.realisations,
                         "study_speedup": times["svd"] / sec,
                         **({"max_abs_diff_damping": dd, "nan_pattern_differences": nan_d}
                            if alg == "fast" else {})})
    return rows


def _ambient_poles(config: Config, batched: bool) -> dict[str, np.ndarray]:
    """Every estimate of an ambient study, from records drawn here: (snr, R, columns, order).

    ``batched``: the realisations' records drawn at once and each column count's estimators
    run on all of them together (``algorithm = "fast"``); otherwise the plain per-record loop,
    one realisation's records drawn at a time and the estimators on one record at a time by
    the batched LAPACK path of one matrix (``"svd"``). The same records either way (realisation
    k's come from ``(seed, k)`` alone).
    """
    from .kernels.ambient import estimate_ambient
    from .signals import ambient_records

    sig, sw, est = config.signal, config.sweep, config.estimate
    sigma = config.noise_sigma()
    methods = tuple(m for m in est.methods if m in _AMBIENT_BUILTINS)
    out = {m: np.empty((len(sw.snr_db), sw.realisations, len(sw.columns), est.order), complex)
           for m in methods}
    if batched:
        y = ambient_records(sig, sw.seed, range(sw.realisations), sigma)
        for j, c in enumerate(sw.columns):
            got = estimate_ambient(y, c, est.order, methods, est.references, est.lag_count(c),
                                   "fast")
            for m in methods:
                out[m][:, :, j] = got[m].poles
        return out
    for k in range(sw.realisations):
        y = ambient_records(sig, sw.seed, [k], sigma)
        for j, c in enumerate(sw.columns):
            for i in range(len(sw.snr_db)):
                got = estimate_ambient(y[i, 0], c, est.order, methods, est.references,
                                       est.lag_count(c), "svd")
                for m in methods:
                    out[m][i, k, j] = got[m].poles
    return out


#: The built-in ambient estimators (``bench.methods.AMBIENT``), timed by :func:`ambient`.
_AMBIENT_BUILTINS = ("next-era", "next-mstd", "ssi-cov", "ssi-dat")


def _largest_pole_gap(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> tuple[float, int]:
    """Largest difference of two runs' poles (each row sorted), and the NaN-pattern count."""
    gap, nans = 0.0, 0
    for m in a:
        x = np.sort_complex(a[m].reshape(-1, a[m].shape[-1]))
        y = np.sort_complex(b[m].reshape(-1, b[m].shape[-1]))
        d = np.abs(x - y)
        finite = np.isfinite(d)
        gap = max(gap, float(d[finite].max()) if finite.any() else 0.0)
        nans += int((np.isnan(x) != np.isnan(y)).sum())
    return gap, nans


def _ambient_grid(config: Config, quick: bool) -> Config:
    """The ambient study perf times: 50 realisations (4, two column counts, one SNR if quick)."""
    sw = config.sweep
    if quick:
        return _variant(config, "fast", realisations=min(sw.realisations, 4),
                        columns=sw.columns[:2], snr=sw.snr_db[:1])
    return _variant(config, "fast", realisations=min(sw.realisations, 50))


def ambient(config: Config, log: Callable[[str], None], repeats: int = 3,
            min_seconds: float = 10.0, peer_records: int = 10) -> list[dict]:
    """The ambient path: batched against the plain per-record loop, and the OMA peers' speed.

    ``ambient`` rows: the study's grid (simulation, correlation functions and every built-in
    ambient estimator) by the plain per-record loop and batched (:func:`_ambient_poles`), in
    ``repeats`` interleaved rounds, each variant repeated for at least ``min_seconds``;
    estimates per second, the speed-up against the loop (``speedup_vs_loop``, the ratio of
    median times, and each round's own), and the largest pole difference between the two.
    A ``simulation`` row times drawing the records alone (its share of both). ``ambient_peers``
    rows: each installed output-only peer (:mod:`bench.peers`) on ``peer_records`` records
    of the study's first column count and SNR, one record at a time as the peers work, beside
    our built-ins batched on the same records (variant ``ours``); records per second. Peers the
    study's lags or references do not suit are left out. Everything runs on one BLAS thread,
    as a run's workers do. Nothing here is asserted by a test.
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        return _ambient_rows(config, log, repeats, min_seconds, peer_records)


def _ambient_rows(config: Config, log: Callable[[str], None], repeats: int, min_seconds: float,
                  peer_records: int) -> list[dict]:
    """:func:`ambient`'s rows, timed in this thread."""
    from . import peers
    from .kernels.ambient import estimate_ambient
    from .signals import ambient_records

    sig, sw, est = config.signal, config.sweep, config.estimate
    methods = tuple(m for m in est.methods if m in _AMBIENT_BUILTINS)
    n = len(methods) * len(sw.snr_db) * len(sw.columns) * sw.realisations
    base = {"estimates": n, "samples": sig.samples, "realisations": sw.realisations,
            "repeats": repeats}

    def sampled(fn) -> tuple[object, float]:
        t0, runs = time.perf_counter(), 0
        while True:
            res = fn()
            runs += 1
            elapsed = time.perf_counter() - t0
            if elapsed >= min_seconds:
                return res, elapsed / runs

    times: dict[str, list[float]] = {"loop": [], "batched": [], "simulation": []}
    results = {}
    sigma = config.noise_sigma()
    for rnd in range(repeats):
        for variant in times:
            log(f"ambient round {rnd + 1}/{repeats}: {variant}, {n} estimates ...")
            if variant == "simulation":
                _, t = sampled(lambda: ambient_records(sig, sw.seed, range(sw.realisations),
                                                       sigma))
            else:
                results[variant], t = sampled(
                    lambda v=variant: _ambient_poles(config, batched=v == "batched"))
            times[variant].append(t)
    gap, nans = _largest_pole_gap(results["batched"], results["loop"])
    loop_t = np.array(times["loop"])
    rows = []
    for variant, ts in times.items():
        ts = np.array(ts)
        ratio = loop_t / ts
        row = {"section": "ambient", "variant": variant, "jobs": 1,
               "seconds": float(np.median(ts)), "seconds_min": float(ts.min()),
               "seconds_max": float(ts.max()), **base,
               "columns": len(sw.columns),
               "speedup_vs_loop": float(np.median(loop_t) / np.median(ts)),
               "round_speedup_median": float(np.median(ratio)),
               "round_speedup_min": float(ratio.min()), "round_speedup_max": float(ratio.max())}
        if variant == "batched":
            row.update(max_abs_diff_poles=gap, nan_pattern_differences=nans)
        rows.append(row)
    c, lags = sw.columns[0], est.lag_count(sw.columns[0])
    y = ambient_records(sig, sw.seed, range(min(peer_records, sw.realisations)), sigma[:1])[0]
    t0 = time.perf_counter()
    estimate_ambient(y, c, est.order, methods, est.references, lags, "fast")
    rows.append({"section": "ambient_peers", "variant": "ours", "study": "+".join(methods),
                 "jobs": 1, "seconds": time.perf_counter() - t0, "estimates": len(y) * len(methods),
                 "samples": sig.samples, "realisations": len(y), "columns": c})
    for name, peer in peers.PEERS.items():
        if peer.excitations != ("ambient",) or not peers.available(name):
            continue
        args = dict(columns=c, order=est.order, dt=sig.dt, lags=lags, references=est.references)
        try:
            peer.estimate(y[:1].copy(), **args)  # first use: its imports are not timed
        except ValueError as exc:
            log(f"ambient peer {name}: not timed ({exc})")
            continue
        log(f"ambient peer {name}: {len(y)} records ...")
        t0 = time.perf_counter()
        peer.estimate(y.copy(), **args)
        rows.append({"section": "ambient_peers", "variant": name, "study": name, "jobs": 1,
                     "seconds": time.perf_counter() - t0, "estimates": len(y),
                     "samples": sig.samples, "realisations": len(y), "columns": c})
    return rows


#: What ``mstd-bench perf`` writes into its output directory.
OUTPUTS = ("perf.csv", "perf.json")


def check_out(out: Path) -> Path:
    """Check, before anything runs, that ``out`` can take the benchmark's files.

    ``out`` must be a new directory that can be created, an empty one, or one holding only an
    earlier benchmark's files (which are replaced).

    Raises
    ------
    UserError
        Naming ``--out`` and what is wrong.
    """
    out = Path(out)
    if not claim_directory(out, OUTPUTS, "a benchmark's"):
        try:
            out.mkdir(parents=True)  # now, not after minutes of timing
        except OSError as exc:
            raise UserError(f"--out {out} cannot be created ({exc.strerror})") from None
        return out
    for name in OUTPUTS:
        if (out / name).exists() and not (out / name).is_file():
            raise UserError(f"{out / name} is not a regular file")
    return out


def _span(row, name: str, digits: int = 1) -> str:
    """``median (min-max)`` of a perf row's per-round ratio ``name``."""
    return (f"{row[name + '_median']:.{digits}f} ({row[name + '_min']:.{digits}f}-"
            f"{row[name + '_max']:.{digits}f})")


def report(table: pd.DataFrame, grid: str, quick: bool) -> list[str]:
    """The benchmark's figures as lines for the terminal."""
    thr = table[table.section == "throughput"].set_index(["variant", "jobs"])
    loop = thr.loc[("loop", 1)]
    f1, f2, ind = thr.loc[("fast", 1)], thr.loc[("fast", 2)], thr.loc[("independent", 2)]
    m = machine()
    lines = [f"grid: {grid}, {int(loop.estimates)} estimates; machine: {m['cpu']}, "
             f"{m['cores']} cores",
             f"timing: median of {int(loop.repeats)} interleaved round(s)"
             + ("" if quick else ", each variant running the study for 10 s or more per round")
             + "; in brackets, each round's own ratio: median (slowest to fastest round)",
             f"plain loop (1 process): {loop.estimates_per_second:10.0f} estimates/s",
             f"fast, 1 worker:         {f1.estimates_per_second:10.0f} estimates/s "
             f"({f1.speedup_vs_loop:.1f}x the loop [{_span(f1, 'round_speedup')}])",
             f"fast, 2 workers:        {f2.estimates_per_second:10.0f} estimates/s "
             f"({f2.speedup_vs_loop:.1f}x the loop [{_span(f2, 'round_speedup')}]; "
             f"{f1.seconds / f2.seconds:.2f}x one worker "
             f"[{_span(f2, 'round_vs_one_worker', 2)}])",
             f"two independent one-worker processes at once: {f1.seconds / ind.seconds:.2f}x "
             f"one worker [{_span(ind, 'round_vs_one_worker', 2)}] (what the machine gives two "
             "workers)",
             f"largest difference from the loop: damping {f2.max_abs_diff_damping:.1e}, "
             f"frequency {f2.max_abs_diff_frequency_hz:.1e} Hz; NaN-pattern differences "
             f"{int(f2.nan_pattern_differences)}"]
    proc = table[table.section == "process"]
    if len(proc):
        s = proc.process_speedup_vs_loop
        ratio = ("not comparable on the quick grid, where start-up and figures dominate"
                 if quick else
                 f"{s.median():.1f}x the plain loop ({s.min():.1f}-{s.max():.1f})")
        lines.append(f"whole `mstd-bench run {grid} --jobs 2` process: median "
                     f"{proc.seconds.median():.2f} s, {ratio}")
    for r in table[(table.section == "studies") & (table.variant == "fast")].itertuples():
        lines.append(f"study {r.study}: fast {r.estimates_per_second:.0f} estimates/s, "
                     f"{r.study_speedup:.1f}x its batched-LAPACK path (largest difference "
                     f"{r.max_abs_diff_damping:.1e})")
    amb = table[table.section == "ambient"].set_index("variant")
    if len(amb):
        b = amb.loc["batched"]
        lines.append(f"ambient (simulation, correlations, NExT and SSI), {int(b.estimates)} "
                     f"estimates: batched {b.estimates_per_second:.0f} estimates/s, "
                     f"{b.speedup_vs_loop:.1f}x the plain per-record loop "
                     f"[{_span(b, 'round_speedup')}]; drawing the records alone "
                     f"{amb.loc['simulation'].seconds / b.seconds:.0%} of the batched time; "
                     f"largest pole difference {b.max_abs_diff_poles:.1e}")
    for r in table[table.section == "ambient_peers"].itertuples():
        lines.append(f"ambient {r.variant} ({r.study}): {r.estimates_per_second:.0f} "
                     f"estimates/s on {int(r.realisations)} records of {int(r.samples):,} "
                     f"samples, c = {int(r.columns)}")
    for r in table[table.section == "identify"].itertuples():
        peak = (f", peak {r.peak_rss_mib:.0f} MiB" if getattr(r, "peak_rss_mib", np.nan)
                == getattr(r, "peak_rss_mib", np.nan) else "")
        orders = (f"orders {HOUR_ORDERS}" if "orders" in str(r.command)
                  else f"order {int(r.order)}")
        lines.append(f"identify ({r.variant}): {int(r.samples):,} samples x {int(r.channels)} "
                     f"channel(s), {orders}: {r.seconds:.2f} s{peak}")
    for r in table[table.section == "startup"].itertuples():
        lines.append(f"mstd-bench {r.variant}: {r.seconds:.2f} s, "
                     f"{r.beyond_interpreter_seconds:.2f} s beyond the interpreter's start")
    for r in table[table.section == "memory"].itertuples():
        lines.append(f"peak memory, {int(r.realisations):,} realisations at one grid point: "
                     f"{r.peak_rss_mib:.0f} MiB")
    return lines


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


#: Columns of the perf table that hold counts (empty in the rows of sections without them).
INTEGER_COLUMNS = ("jobs", "repeats", "estimates", "samples", "realisations",
                   "nan_pattern_differences", "round", "runs", "channels", "order", "columns")


def table(rows: list[dict]) -> pd.DataFrame:
    """Tidy perf table with rates and speed-ups against the loop of the same section.

    Counts are integers (:data:`INTEGER_COLUMNS`, pandas' nullable ``Int64``), written as
    ``100``, not ``100.0``, in the rows that have them.
    """
    df = pd.DataFrame(rows)
    df["estimates_per_second"] = df["estimates"] / df["seconds"]
    base = df[(df.section == "throughput") & (df.variant == "loop")]
    if len(base):
        # the ratio of median times; per-round ratios are in round_speedup*
        # (the ambient section's rows carry their own, against the ambient loop)
        own = df["speedup_vs_loop"] if "speedup_vs_loop" in df else np.nan
        df["speedup_vs_loop"] = np.where(df.section == "throughput",
                                         df["estimates_per_second"]
                                         / base["estimates_per_second"].iloc[0], own)
    return nullable_integers(df, INTEGER_COLUMNS)


_IDENTIFY_SCRIPT = _PEAK + """
import sys
from bench.cli import app
out, args = sys.argv[1], sys.argv[2:]
try:
    app(args, standalone_mode=False)
except SystemExit:
    pass
with open(out, "w") as f:
    f.write(str(_peak_kib()))
"""


def identify_speed(samples: tuple[int, ...] = (10_000, 100_000), channels: tuple[int, ...] = (1, 3),
                   order: int = 8, repeats: int = 3, log: Callable[[str], None] = lambda _: None,
                   workdir: Path | None = None, hour: bool = False) -> list[dict]:
    """Time and peak memory of identifying a long record, by the command and by the function.

    For each record length and channel count a synthetic free decay (modes at 5, 12 and 31 Hz,
    damping 1-2 %, dt = 1 ms, white noise of 1 % of the first mode's amplitude, drawn from
    ``default_rng([2026, N, p])``) is written as ``.npy``. ``command``: ``mstd-bench identify
    REC.npy --dt 0.001 --order ORDER`` at the default column count, each of ``repeats`` runs in
    a fresh Python process, wall time from start to exit (start-up, imports, reading,
    identification and printing) and the process's peak resident memory. ``function``:
    :func:`bench.identify` on the array in this process (one BLAS thread, as the command), the
    median of ``repeats`` calls. With ``hour``, also an hour of 100 Hz data on 10 channels
    (:data:`HOUR_SAMPLES` x :data:`HOUR_CHANNELS`, five modes) identified with a stabilisation
    diagram of orders :data:`HOUR_ORDERS` (``order`` in its rows is the diagram's highest).
    Nothing here is asserted by a test.

    Returns
    -------
    list of dict
        Tidy rows: ``section`` ("identify"), ``variant``, ``samples``, ``channels``, ``order``,
        ``columns``, ``seconds`` (median) with ``seconds_min`` / ``seconds_max``, ``repeats``,
        ``peak_rss_mib`` (command only) and ``command``.
    """
    import tempfile

    from .identification import default_columns
    from .signals import Mode, SignalModel

    rows = []
    # the records are scratch, removed however this ends (an interrupt too), unless the
    # caller gave the directory
    with contextlib.ExitStack() as scratch:
        tmp = Path(workdir) if workdir is not None else Path(
            scratch.enter_context(tempfile.TemporaryDirectory(prefix="mstd-id-")))
        for n in samples:
            for p in channels:
                model = SignalModel((Mode(1.0, 5.0, 0.01), Mode(0.7, 12.0, 0.02),
                                     Mode(0.4, 31.0, 0.015)), 1e-3, n, "Hz")
                shape = np.array([1.0, -0.6, 0.3, 0.8][:p])
                y = model.clean()[:, None] * shape + 0.01 * np.random.default_rng(
                    [2026, n, p]).standard_normal((n, p))
                rec = tmp / f"record_{n}x{p}.npy"
                base = {"section": "identify", "samples": n, "channels": p, "order": order,
                        "columns": default_columns(n, order), "repeats": repeats}
                rows += _time_identify(y, rec, ["--dt", "0.001", "--order", str(order)],
                                       {"dt": 1e-3, "order": order}, base, repeats, log)
        rows += _hour_record(tmp, repeats, log) if hour else []
    return rows


def _time_identify(y: np.ndarray, rec: Path, options: list[str], kwargs: dict, base: dict,
                   repeats: int, log: Callable[[str], None]) -> list[dict]:
    """The command on ``rec`` (``y`` saved) in fresh processes and the function on ``y``: rows."""
    import shlex

    from threadpoolctl import threadpool_limits

    from .api import identify

    np.save(rec, y)
    args = ["identify", str(rec), *options]
    cmd = shlex.join(["mstd-bench", *args])
    times, peaks = [], []
    for k in range(repeats):
        log(f"identify: {cmd} ({k + 1}/{repeats}) ...")
        out = rec.with_suffix(".rss")
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", _IDENTIFY_SCRIPT, str(out), *args],
                       check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
        peaks.append(int(out.read_text()) / 1024.0)
    rows = [{**base, "variant": "command", "seconds": float(np.median(times)),
             "seconds_min": float(min(times)), "seconds_max": float(max(times)),
             "peak_rss_mib": float(max(peaks)), "command": cmd}]
    times = []
    with threadpool_limits(1):
        for _ in range(repeats):
            t0 = time.perf_counter()
            identify(y, axis=0, channel_axis=1, **kwargs)
            times.append(time.perf_counter() - t0)
    shown = ", ".join(f"{k}={v!r}" for k, v in kwargs.items())
    rows.append({**base, "variant": "function", "seconds": float(np.median(times)),
                 "seconds_min": float(min(times)), "seconds_max": float(max(times)),
                 "peak_rss_mib": np.nan,
                 "command": f"bench.identify(y, {shown}, axis=0, channel_axis=1)"})
    return rows


#: The long record of :func:`identify_speed`'s ``hour`` case: an hour at 100 Hz on 10 channels,
#: identified with a stabilisation diagram of these orders.
HOUR_SAMPLES, HOUR_CHANNELS, HOUR_DT, HOUR_ORDERS = 360_000, 10, 0.01, "2:60:2"


def _hour_record(tmp: Path, repeats: int, log: Callable[[str], None]) -> list[dict]:
    """An hour of 100 Hz data on 10 channels (five modes, 1 % noise) through a diagram 2..60."""
    from .identification import default_columns
    from .signals import Mode, SignalModel

    n, p = HOUR_SAMPLES, HOUR_CHANNELS
    modes = (Mode(1.0, 1.2, 0.01), Mode(0.8, 3.4, 0.015), Mode(0.6, 7.9, 0.01),
             Mode(0.5, 13.1, 0.02), Mode(0.4, 21.7, 0.012))
    rng = np.random.default_rng([2026, n, p])
    shapes = rng.uniform(-1.0, 1.0, (len(modes), p))
    y = sum(SignalModel((m,), HOUR_DT, n, "Hz").clean()[:, None] * shapes[k]
            for k, m in enumerate(modes))
    y = y + 0.01 * rng.standard_normal((n, p))
    top = int(HOUR_ORDERS.split(":")[1])
    base = {"section": "identify", "samples": n, "channels": p, "order": top,
            "columns": default_columns(n, top), "repeats": repeats}
    return _time_identify(y, tmp / f"record_{n}x{p}.npy",
                          ["--dt", str(HOUR_DT), "--orders", HOUR_ORDERS],
                          {"dt": HOUR_DT, "orders": range(2, top + 1, 2)}, base, repeats, log)


def benchmark(config: Config, name: str, out: Path | None, *, quick: bool = False,
              with_scaling: bool = True, repeats: int | None = None,
              log: Callable[[str], None] = lambda _msg: None) -> tuple[pd.DataFrame, Path]:
    """The whole benchmark of ``config``'s grid: every section timed, perf.csv and perf.json written.

    Parameters
    ----------
    config : Config
        The study whose grid is timed.
    name : str
        How the study was named (``--config``), for perf.json's record of the command.
    out : Path or None
        The output directory, already claimed (:func:`check_out`); ``None``: a new temporary
        directory, made only when there is something to write (an interrupted benchmark
        leaves nothing behind).
    quick : bool
        A small grid, for the code path in seconds.
    with_scaling : bool
        Also time against N and realisations (:func:`scaling`).
    repeats : int, optional
        Interleaved timing rounds, the median taken (default 3, 1 with ``quick``).
    log : callable
        Called with each progress line.

    Returns
    -------
    table : DataFrame
        perf.csv's rows (:func:`table`).
    out : Path
        The directory written.
    """
    import shlex
    import tempfile

    from .config import load_config
    from .files import atomic_text
    from .jsonout import dumps
    from .shipped import shipped
    from .store import git_state, versions, write_csv

    cfg = config
    if quick:
        cols = cfg.sweep.columns[:: max(1, len(cfg.sweep.columns) // 5)]
        cfg = dataclasses.replace(cfg, sweep=dataclasses.replace(
            cfg.sweep, realisations=min(cfg.sweep.realisations, 20), columns=cols))
        cfg = dataclasses.replace(cfg, points=())
    rounds = repeats if repeats is not None else (1 if quick else 3)
    rows = throughput(cfg, log, repeats=rounds, min_seconds=0.0 if quick else 10.0)
    loop_seconds = next(r["seconds"] for r in rows
                        if r["section"] == "throughput" and r["variant"] == "loop")
    rows += process(cfg, loop_seconds, rounds, 2, log)
    rows += studies({n: load_config(shipped(n)) for n in ("methods", "mimo")}, log, quick=quick)
    rows += ambient(_ambient_grid(load_config(shipped("ambient")), quick), log, repeats=rounds,
                    min_seconds=0.0 if quick else 10.0, peer_records=2 if quick else 10)
    rows += identify_speed(samples=(10_000,) if quick else (10_000, 100_000),
                           channels=(1,) if quick else (1, 3), repeats=1 if quick else 5, log=log,
                           hour=not quick)
    rows += startup(3 if quick else 7, log)
    counts = (100, 1000) if quick else (1000, 100_000)
    rows += memory(cfg, counts, log)
    if with_scaling:
        samples = (200, 400) if quick else (200, 500, 1000, 2000, 4000)
        reals = (20, 100) if quick else (100, 1000, 10_000)
        rows += scaling(cfg, samples, reals, loop_max_samples=400 if quick else 1000, log=log)
    result = table(rows)
    if out is None:
        out = Path(tempfile.mkdtemp(prefix="mstd-bench-perf-"))
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "perf.csv", result)
    atomic_text(out / "perf.json", dumps(
        {"machine": machine(), "config": name, "quick": quick, "repeats": rounds,
         "command": shlex.join(  # the options in effect (argv is not this command's in tests)
             ["mstd-bench", "perf", "--config", name, "--out", str(out), "--repeats",
              str(rounds)] + (["--quick"] if quick else []) + ([] if with_scaling else ["--no-scaling"])),
         "versions": versions(),
         "git": git_state()}, indent=2) + "\n")
    return result, out
