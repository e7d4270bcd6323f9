"""Sweep orchestration: grid -> work units -> joblib workers -> per-realisation arrays.

A work unit is one column count and one contiguous block of realisations, at every SNR and for
every method, so each realisation's noise is drawn once per unit and shared (common random
numbers across SNRs, paired design across methods). Each realisation's noise depends on
``(seed, k)`` only, and each unit's arrays are assembled into a fixed position, so the results
are the same whatever the worker count, the chunk size or the completion order.

No file I/O and no plotting here: a caller passes ``on_unit`` to store units as they finish.
"""

from __future__ import annotations

import os
import signal
import threading
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
from joblib import Parallel, delayed
from threadpoolctl import threadpool_limits

from . import signals
from .config import Config
from .kernels import assign_to_modes, continuous_poles, estimate_poles, frequency_damping


@dataclass(frozen=True)
class WorkUnit:
    """Column count ``columns`` for realisations ``start .. stop - 1``."""

    columns: int
    start: int
    stop: int

    @property
    def key(self) -> str:
        """A file-name-safe identifier."""
        return f"c{self.columns:05d}_k{self.start:08d}-{self.stop:08d}"


@dataclass(frozen=True)
class UnitResult:
    """Per-realisation estimates of one unit, paired with the true modes.

    ``damping`` and ``frequency_hz`` have shape (methods, snr, stop - start, modes), in the
    config's method and SNR order and mode order; NaN marks a mode not found (a failure).
    """

    unit: WorkUnit
    damping: np.ndarray
    frequency_hz: np.ndarray


@dataclass(frozen=True)
class SweepResult:
    """All per-realisation estimates: arrays of shape (methods, snr, columns, realisations, modes)."""

    damping: np.ndarray
    frequency_hz: np.ndarray


def plan(config: Config) -> list[WorkUnit]:
    """Work units of a study, costliest first.

    The cost of a unit grows with the square of the smaller Hankel side ``min(N - c, c + 1)``
    and with its realisation count; dispatching the costliest first (longest processing time
    first) keeps two workers busy to the end. Order never changes a result: each unit's
    arrays go to a fixed place.
    """
    r, chunk, n = config.sweep.realisations, config.run.chunk, config.signal.samples
    units = [WorkUnit(c, k, min(k + chunk, r))
             for c in config.sweep.columns for k in range(0, r, chunk)]
    return sorted(units, key=lambda u: -(min(n - u.columns, u.columns + 1) ** 2
                                         * (u.stop - u.start)))


def paired_modes(poles: np.ndarray, dt: float, s_true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frequency (Hz) and damping of each true mode's paired pole, shape (R, modes) each."""
    return frequency_damping(assign_to_modes(continuous_poles(poles, dt), s_true))


def run_unit(config: Config, unit: WorkUnit) -> UnitResult:
    """Compute one work unit (one BLAS thread: parallelism is across units)."""
    sig = config.signal
    with threadpool_limits(limits=1, user_api="blas"):
        ch = sig.channel_shape
        noise = signals.standard_noise(config.sweep.seed, range(unit.start, unit.stop),
                                       sig.samples, ch)
        sigma = sig.noise_sigma(np.array(config.sweep.snr_db))  # (snr, *ch)
        sigma = sigma.reshape(len(sigma), 1, 1, *ch)
        y = sig.clean()[None, None] + sigma * noise[None]
        n_snr, n_r = y.shape[:2]
        y = y.reshape(n_snr * n_r, sig.samples, *ch)
        shape = (len(config.estimate.methods), n_snr, n_r, len(sig.modes))
        damping = np.empty(shape)
        freq = np.empty(shape)
        est = config.estimate
        poles = estimate_poles(y, unit.columns, est.order, est.methods, est.algorithm)
        for i, method in enumerate(est.methods):
            f, d = paired_modes(poles[method].poles, sig.dt, sig.true_poles)
            freq[i] = f.reshape(shape[1:])
            damping[i] = d.reshape(shape[1:])
    return UnitResult(unit, damping, freq)


BACKENDS = ("loky", "dask")


def start_workers(jobs: int) -> None:
    """Start (or reuse) the pool of ``jobs`` local worker processes, ignoring SIGINT.

    Ctrl-C goes to the whole process group: a worker caught in its start-up would print a
    traceback, and workers that stop on their own race the parent's shutdown. Workers started
    while the parent ignores SIGINT inherit that (an ignored signal stays ignored across exec),
    so only the parent handles Ctrl-C and it stops the pool. A Ctrl-C during the start-up
    itself (well under a second) is therefore not seen.
    """
    main = threading.current_thread() is threading.main_thread()  # only it may set handlers
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        Parallel(n_jobs=jobs)(delayed(os.getpid)() for _ in range(jobs))
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)


def execute(
    config: Config,
    units: Iterable[WorkUnit],
    jobs: int,
    on_unit: Callable[[UnitResult], None],
    backend: str = "loky",
    scheduler: str | None = None,
) -> None:
    """Run ``units``, calling ``on_unit`` in the parent as each finishes.

    Parameters
    ----------
    jobs : int
        Local worker processes (``loky``); with ``dask`` the cluster's workers are used.
    backend : {"loky", "dask"}
        ``dask`` runs the units on the Dask cluster at ``scheduler`` through joblib's Dask
        backend (needs ``dask[distributed]``); results are identical to a local run.
    """
    units = list(units)
    if not units:
        return
    if backend == "dask":
        from dask.distributed import Client
        from joblib import parallel_config

        with Client(scheduler) as client, parallel_config(backend="dask", client=client):
            parallel = Parallel(n_jobs=-1, return_as="generator_unordered")
            for res in parallel(delayed(run_unit)(config, u) for u in units):
                on_unit(res)
        return
    if jobs == 1:
        for u in units:
            on_unit(run_unit(config, u))
        return
    start_workers(jobs)
    # one unit per dispatch: units are coarse (0.1 s and up) and come costliest first, and
    # joblib's automatic batching would undo that order and leave one worker idle at the end
    parallel = Parallel(n_jobs=jobs, return_as="generator_unordered", batch_size=1)
    with warnings.catch_warnings():
        # on Ctrl-C joblib warns that queued units were cancelled: the caller reports that
        warnings.filterwarnings("ignore", message=".*tasks which were still being processed")
        try:
            for res in parallel(delayed(run_unit)(config, u) for u in units):
                on_unit(res)
        except KeyboardInterrupt:
            # stop the worker pool before exiting so that its resource tracker has nothing
            # left to report as leaked
            from joblib.externals.loky import get_reusable_executor

            get_reusable_executor().shutdown(wait=True, kill_workers=True)
            raise


def assemble(config: Config, results: Iterable[UnitResult]) -> SweepResult:
    """Place unit results into the full arrays (methods, snr, columns, realisations, modes)."""
    shape = (
        len(config.estimate.methods),
        len(config.sweep.snr_db),
        len(config.sweep.columns),
        config.sweep.realisations,
        len(config.signal.modes),
    )
    damping = np.full(shape, np.nan)
    freq = np.full(shape, np.nan)
    filled = np.zeros(shape[2:4], dtype=bool)
    col_index = {c: j for j, c in enumerate(config.sweep.columns)}
    for res in results:
        j, sl = col_index[res.unit.columns], slice(res.unit.start, res.unit.stop)
        damping[:, :, j, sl] = res.damping
        freq[:, :, j, sl] = res.frequency_hz
        filled[j, sl] = True
    if not filled.all():
        raise RuntimeError("internal error: some work units are missing from the sweep")
    return SweepResult(damping, freq)


def run_sweep(config: Config, jobs: int | None = None) -> SweepResult:
    """Run a whole study in memory (no storage) and return the per-realisation arrays."""
    collected: list[UnitResult] = []
    execute(config, plan(config), jobs or config.run.jobs, collected.append)
    return assemble(config, collected)
