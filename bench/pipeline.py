"""A study from validated config to finished run directory: sweep, store, tables, figures.

The glue between :mod:`bench.sweep` (compute), :mod:`bench.store` (files), :mod:`bench.stats`
(tables) and :mod:`bench.plotting` (figures); the CLI calls only this and reports.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from . import claims, plotting, stats
from .config import Config
from .store import CLAIMS, DIFFERENCES, MANIFEST, SUMMARY, TRENDS, RunStore, StoreError, utc_now, write_csv
from .sweep import UnitResult, assemble, execute, plan


@dataclass(frozen=True)
class RunOutcome:
    """What a finished run reports: where it is, how much was resumed, how many failures."""

    out: Path
    units: int
    resumed: int
    estimates: int
    failures: int
    empty_points: int
    figures: list[Path]


def run_study(
    config: Config,
    out: Path,
    *,
    jobs: int,
    force: bool = False,
    command: str | None = None,
    on_progress: Callable[[int], None] | None = None,
    on_start: Callable[[int], None] | None = None,
    backend: str = "loky",
    scheduler: str | None = None,
    replace_finished: bool = False,
) -> RunOutcome:
    """Run (or resume) ``config`` into ``out`` and write tables, figures and manifest.

    Parameters
    ----------
    config : Config
    out : Path
        Run directory; finished work units already stored there for the same study are reused.
    jobs : int
        Worker processes.
    force : bool
        Discard whatever the directory holds and start afresh.
    command : str, optional
        The command line, recorded in the manifest.
    on_start, on_progress : callable, optional
        Told the number of units still to compute, then 1 per finished unit.
    backend, scheduler : str
        See :func:`bench.sweep.execute`.
    replace_finished : bool
        Start afresh over a finished run of another study (see :meth:`RunStore.open`).
    """
    store = RunStore(out, config)
    manifest = store.open(force=force, command=command, replace_finished=replace_finished)
    units = plan(config)
    results: list[UnitResult] = []
    todo = []
    for unit in units:
        stored = store.load_unit(unit)
        if stored is None:
            todo.append(unit)
        else:
            results.append(stored)
    resumed = len(results)
    if on_start:
        on_start(len(todo))

    def finished(res: UnitResult) -> None:
        store.save_unit(res)
        results.append(res)
        if on_progress:
            on_progress(1)

    execute(config, todo, jobs, finished, backend=backend, scheduler=scheduler)
    sweep = assemble(config, results)
    summary = stats.summary_table(config, sweep)
    differences = stats.differences_table(config, sweep)
    trends = stats.trends_table(config, sweep)
    tables = {SUMMARY: summary, DIFFERENCES: differences, TRENDS: trends}
    if {"era", "mstd"} <= set(config.estimate.methods):
        tables[CLAIMS] = claims.evaluate(summary, differences, trends, config.signal.samples)
    store.write_tables(tables)
    figures = render(out)
    manifest.update(
        finished_utc=utc_now(),
        status="complete",
        units=len(units),
        resumed_units=resumed,
        jobs=jobs,
        backend=backend,
        failures=int(summary.failures.sum()),
    )
    store.write_manifest(manifest)
    return RunOutcome(
        out=Path(out),
        units=len(units),
        resumed=resumed,
        estimates=int(summary.realisations.sum()),
        failures=int(summary.failures.sum()),
        empty_points=int((summary.failures == summary.realisations).sum()),
        figures=figures,
    )


def _title(out: Path) -> str:
    """A figure title from the run's manifest: study, realisations, seed, frequency reading."""
    try:
        m = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
        cfg = m["config"]
        return (f"{cfg['name']}: {cfg['sweep']['realisations']} realisations, seed {m['seed']}, "
                f"frequencies read as {cfg['signal']['frequency_unit']}")
    except (OSError, ValueError, KeyError, TypeError):
        return out.name


def render(out: Path) -> list[Path]:
    """(Re-)render a run directory's figures from its tables."""
    out = Path(out)
    path = out / DIFFERENCES
    if not path.exists():
        raise StoreError(f"{path} not found: is {out} a finished run directory?")
    differences = pd.read_csv(path)
    title = _title(out)
    figures = []
    if not differences.empty:
        figures += plotting.plot_fig1(differences, out / "fig1", title=title)
    summary = pd.read_csv(out / SUMMARY)
    if "efficiency_damping" in summary:
        figures += plotting.plot_efficiency(summary, out / "efficiency", title=title)
    return figures


def verify(out: Path, ratio: float = 0.5) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Judge the Note's claims on a finished run's tables; writes ``claims.csv`` beside them.

    Returns
    -------
    (claims, verdicts) : DataFrame, DataFrame
        Every claim part per SNR and mode, and one verdict line per claim.
    """
    out = Path(out)
    tables = {}
    for name in (SUMMARY, DIFFERENCES, TRENDS, MANIFEST):
        path = out / name
        if not path.exists():
            raise StoreError(f"{path} not found: is {out} a finished run directory?")
    manifest = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
    for name in (SUMMARY, DIFFERENCES, TRENDS):
        tables[name] = pd.read_csv(out / name)
    judged = claims.evaluate(tables[SUMMARY], tables[DIFFERENCES], tables[TRENDS],
                             manifest["config"]["signal"]["samples"], ratio=ratio)
    write_csv(out / CLAIMS, judged)
    snrs = manifest["config"]["sweep"]["snr_db"]
    return judged, claims.verdicts(judged, snrs[0] if snrs else None)
