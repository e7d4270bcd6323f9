"""A study from validated config to finished run directory: sweep, store, tables, figures.

The glue between :mod:`bench.sweep` (compute), :mod:`bench.store` (files), :mod:`bench.stats`
(tables), :mod:`bench.claims` (verdicts) and :mod:`bench.plotting` (figures); the CLI calls only
this and reports. Every check that can refuse a run (the backend, the memory, the run directory)
is made before anything is written.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from .config import Config
from .store import (
    CLAIMS,
    DIFFERENCES,
    SUMMARY,
    TABLES,
    TIMING,
    TRENDS,
    RunDirectory,
    RunStore,
    StoreError,
    claim_outputs,
    locked,
    read_run,
    remove_temporaries,
    write_csv,
)
from .sweep import (
    BackendError,
    DaskBackend,
    LocalBackend,
    assemble,
    check_memory,
    plan,
    stop_workers,
)
from .work import UnitResult

if TYPE_CHECKING:
    from collections.abc import Callable

    import pandas as pd

#: Figures a run renders, by file stem, and the formats each is written in.
FIGURES = ("fig1", "efficiency")
FORMATS = ("png", "pdf")
#: What a run writes (a study of many points also writes further pages of its figures).
OUTPUTS = TABLES + tuple(f"{stem}.{ext}" for stem in FIGURES for ext in FORMATS)


def figure_names(config: Config, stems=FIGURES) -> tuple[str, ...]:
    """The files the figures ``stems`` of a run of ``config`` are written to, every page."""
    from .plotting import page_count, page_stem  # arithmetic only: no matplotlib

    modes = len(config.signal.modes)
    rows = modes * config.n_points
    pages = [page_stem(stem, k) for stem in stems
             for k in range(1, page_count(rows, modes, len(config.sweep.snr_db),
                                          by_snr=stem == "efficiency") + 1)]
    return tuple(f"{stem}.{ext}" for stem in pages for ext in FORMATS)


def outputs(config: Config) -> tuple[str, ...]:
    """Every file a run of ``config`` may write: its tables and every page of its figures."""
    return TABLES + figure_names(config)


class Reporter(Protocol):
    """What a run tells its caller as it goes (the CLI draws a progress bar from it)."""

    def start(self, todo: int) -> None:
        """``todo`` work units are left to compute."""

    def advance(self, done: int) -> None:
        """``done`` more units have finished."""

    def warn(self, message: str) -> None:
        """Something the user should know that does not stop the run."""


class _Silent:
    def start(self, todo: int) -> None:
        pass

    def advance(self, done: int) -> None:
        pass

    def warn(self, message: str) -> None:
        pass


@dataclass(frozen=True)
class RunOutcome:
    """What a finished run reports: where it is, how much was resumed, how many failures.

    ``failures`` counts mode estimates without a pole, ``misidentified`` those whose pole lay
    outside the mode's gate, ``empty_points`` the grid rows without a resolved realisation.
    """

    out: Path
    units: int
    resumed: int
    estimates: int
    failures: int
    empty_points: int
    figures: list[Path]
    misidentified: int = 0


def make_backend(backend: str, jobs: int, scheduler: str | None, units: int):
    """The backend a run asks for, checked (and a Dask scheduler connected to) now.

    Raises
    ------
    BackendError
        For an unknown backend, a scheduler without ``dask`` or ``dask`` without one, or a
        scheduler that cannot be reached.
    """
    if backend == "dask":
        if not scheduler:
            raise BackendError("--backend dask needs --scheduler ADDRESS "
                               "(e.g. tcp://127.0.0.1:8786)")
        return DaskBackend(scheduler)
    if backend != "loky":
        raise BackendError(f"--backend = {backend!r}: must be 'loky' or 'dask'")
    if scheduler:
        raise BackendError(f"--scheduler = {scheduler!r} is only used with --backend dask")
    return LocalBackend(jobs, units)


def _outputs(config: Config, out: Path, figures: bool) -> tuple[str, ...]:
    """The names a run of ``config`` into ``out`` writes (checked before any work).

    ``claims.csv`` is written where the Note's claims apply (ERA and MSTD, or NExT-ERA and
    NExT-MSTD on ambient records: :func:`bench.claims.pair`); telling that needs
    the claims module (pandas, scipy), which is imported here only when a ``claims.csv`` lies
    in ``out`` (to know whether it is in the way): elsewhere it is counted as written.
    """
    names = [SUMMARY, DIFFERENCES, TRENDS, TIMING]
    claims_file = Path(out) / CLAIMS
    if claims_file.exists() or claims_file.is_symlink():
        from . import claims

        if claims.applies(config.estimate.methods, config.estimate.reference):
            names.append(CLAIMS)
    else:
        names.append(CLAIMS)
    if figures:
        # as _figures draws them: Fig. 1 where there are differences (a method besides the
        # reference), the efficiency figure always
        stems = ["fig1"] * (len(config.estimate.methods) > 1) + ["efficiency"]
        names += figure_names(config, stems)
    return tuple(names)


def check_run_directory(config: Config, out: Path, *, force: bool = False,
                        replace_finished: bool = False, figures: bool = True) -> None:
    """Every refusal :func:`run_study` would make of ``out``, made now with nothing written.

    Raises
    ------
    StoreError
        As :meth:`bench.store.RunStore.check`.
    """
    RunStore(out, config).check(force=force, replace_finished=replace_finished,
                                outputs=_outputs(config, out, figures))


def _import_tables() -> None:
    import importlib

    for name in ("pandas", "bench.stats", "bench.claims"):
        importlib.import_module(name)


def run_study(
    config: Config,
    out: Path,
    *,
    jobs: int | None = None,
    force: bool = False,
    command: str | None = None,
    reporter: Reporter | None = None,
    backend: str = "loky",
    scheduler: str | None = None,
    replace_finished: bool = False,
    figures: bool = True,
) -> RunOutcome:
    """Run (or resume) ``config`` into ``out`` and write tables, figures and manifest.

    Parameters
    ----------
    config : Config
    out : Path
        Run directory; finished work units already stored there for the same study are reused.
    jobs : int, optional
        Worker processes (default: the config's), capped at the CPUs available.
    force : bool
        Replace what an earlier run of another study wrote into ``out``.
    command : str, optional
        The command line, recorded in the provenance record (and the lock).
    reporter : Reporter, optional
        Told of the work left, of progress and of warnings.
    backend, scheduler : str
        ``loky`` (local processes) or ``dask`` with a scheduler address.
    replace_finished : bool
        Start afresh over a finished run of another study (see :meth:`RunStore.open`).
    figures : bool
        Draw the figures (``mstd-bench plot`` draws them later otherwise).

    Raises
    ------
    UserError
        (``ConfigError``, ``BackendError``, ``StoreError``) before anything is written, when
        the run cannot be made as asked. ``KeyboardInterrupt`` and any error during the work
        leave the manifest's status ``interrupted`` or ``failed`` and the finished units kept.
    """
    reporter = reporter or _Silent()
    # pandas and scipy are needed only once the sweep is done: import them while it starts
    threading.Thread(target=_import_tables, name="mstd-bench-imports", daemon=True).start()
    units = plan(config)
    runner = make_backend(backend, jobs or config.run.jobs, scheduler, len(units))
    try:
        if runner.note:
            reporter.warn(runner.note)
        check_memory(config, runner.workers)
        store = RunStore(out, config)
        store.open(force=force, command=command, replace_finished=replace_finished,
                   outputs=_outputs(config, out, figures))
        try:
            return _work(store, runner, units, reporter, figures)
        except BaseException as exc:
            store.abandon(exc)
            raise
    finally:
        runner.close()


def _work(store: RunStore, runner, units, reporter: Reporter, draw_figures: bool) -> RunOutcome:
    config = store.config
    shape = (len(config.estimate.methods), len(config.sweep.snr_db))
    tail = (len(config.signal.modes),)
    results: list[UnitResult] = []
    todo = []
    for unit in units:
        stored = store.load_unit(unit, shape + (unit.stop - unit.start,) + tail)
        (todo if stored is None else results).append(stored or unit)
    resumed = len(results)
    if store.damaged:
        reporter.warn(f"{len(store.damaged)} stored work file(s) in {store.chunk_dir} were "
                      f"damaged and are recomputed (e.g. {store.damaged[0]})")
    reporter.start(len(todo))

    def finished(res: UnitResult) -> None:
        store.save_unit(res)
        results.append(res)
        reporter.advance(1)

    # the table and claim modules (pandas, scipy) were imported meanwhile (see run_study)
    from . import claims, stats

    runner.run(config, todo, finished)
    found = stats.study_tables(config, [assemble(config, results, p)
                                        for p in range(config.n_points)])
    tables = {SUMMARY: found["summary"], DIFFERENCES: found["differences"],
              TRENDS: found["trends"], TIMING: stats.timing_table(results)}
    if claims.applies(config.estimate.methods, config.estimate.reference):
        tables[CLAIMS] = claims.judge(config.to_dict(), tables[SUMMARY], tables[DIFFERENCES],
                                      tables[TRENDS])
    jobs, left_out = _figures(RunDirectory(store.root, store.manifest), tables[SUMMARY],
                              tables[DIFFERENCES]) if draw_figures else ([], [])
    for note in left_out:
        reporter.warn(note)
    # every name into the manifest before any file is written: the tool replaces only what
    # its manifest lists
    store.claim({**{name: len(table) for name, table in tables.items()},
                 **dict.fromkeys(_names(jobs))})
    for name, table in tables.items():
        store.write_table(name, table)
    figures = _draw_all(store.root, jobs, runner)
    summary = tables[SUMMARY]
    store.finish("complete", units=len(units), failures=int(summary.failures.sum()),
                 misidentified=int(summary.misidentified.sum()),
                 provenance={"resumed_units": resumed, "jobs": runner.workers,
                             "backend": runner.name})
    return RunOutcome(
        out=store.root,
        units=len(units),
        resumed=resumed,
        estimates=int(summary.realisations.sum()),
        failures=int(summary.failures.sum()),
        empty_points=int((summary.resolution_rate == 0).sum()),
        figures=figures,
        misidentified=int(summary.misidentified.sum()),
    )


def _figures(run: RunDirectory, summary: pd.DataFrame, differences: pd.DataFrame,
             x: str = "columns") -> tuple[list[tuple], list[str]]:
    """What a run's figures are, page by page, and what they leave out.

    Returns
    -------
    jobs : list of tuple
        ``(stem, plot function name, table, keywords)`` per page (see
        :func:`bench.plotting.layout`).
    left_out : list of str
        One message per figure too large for its pages, naming what is not drawn.
    """
    from . import plotting  # its layout needs no matplotlib

    keys = tuple(run.key_columns())
    sig = run.config["signal"]
    mimo = sig.get("outputs", 1) * sig.get("inputs", 1) > 1
    unit = sig.get("frequency_unit", "rad/s")
    xlabel = ("block column count c (block columns of $H_1$)" if mimo
              else "Hankel column count c (columns of $H_1$)")
    suffix = "" if x == "columns" else f"-vs-{x}"
    kw = dict(title=run.title(), x=x, keys=keys, xlabel=xlabel, unit=unit)
    figures = []
    if not differences.empty:
        figures.append(("fig1" if x == "columns" else "differences" + suffix, "plot_differences",
                        differences))
    if "efficiency_damping" in summary:
        figures.append(("efficiency" + suffix, "plot_efficiency", summary))
    jobs, left_out = [], []
    for stem, plot, table in figures:
        pages, left = plotting.layout(plot, table, x, keys, unit)
        jobs += [(plotting.page_stem(stem, k), plot, page, {**kw, **page_kw})
                 for k, (page, page_kw) in enumerate(pages, 1)]
        if left:
            left_out.append(f"{stem}: {left}")
    return jobs, left_out


def _names(jobs: list[tuple]) -> list[str]:
    """The files the figures ``jobs`` (of :func:`_figures`) are written to."""
    return [f"{stem}.{fmt}" for stem, *_ in jobs for fmt in FORMATS]


def draw(stem: Path, plot: str, table: pd.DataFrame, kw: dict) -> list[Path]:
    """Build one figure from its table and write it in every format.

    A unit of work a worker process can take: matplotlib is imported where the figure is drawn.
    """
    from . import plotting

    return plotting.save(getattr(plotting, plot)(table, **kw), stem, FORMATS)


def _draw_all(root: Path, jobs: list[tuple], runner=None) -> list[Path]:
    """Every figure, on the run's worker processes when it has two or more, else here.

    On worker processes, each figure is drawn in a process of its own: drawing is the costliest
    step after the sweep.
    """
    # absolute: a reused worker process keeps the directory it was started in, not ours
    root = Path(root).absolute()
    tasks = [(root / stem, plot, table, kw) for stem, plot, table, kw in jobs]
    if runner is not None and getattr(runner, "workers", 1) > 1 and len(tasks) > 1:
        try:
            return [p for paths in runner.map(draw, tasks) for p in paths]
        except BaseException:
            if isinstance(runner, LocalBackend):
                # the other figures' workers stop too, so that none writes on after the run
                # has recorded its end and removed what was left half-written
                stop_workers()
            raise
    return [p for task in tasks for p in draw(*task)]


def render(out: Path, command: str | None = None, x: str = "columns",
           warn: Callable[[str], None] | None = None, jobs: int = 2) -> list[Path]:
    """(Re-)render a finished run directory's figures from its tables, against ``x``.

    ``x`` is ``columns`` (the default, giving the Note's Fig. 1), ``snr_db`` or any swept field
    of the study.

    Parameters
    ----------
    warn : callable, optional
        Told, in one line per figure, what a figure too large for its pages leaves out.
    jobs : int
        Local worker processes the pages are drawn on (capped at the CPUs and the pages; 1
        draws them in this process).

    Raises
    ------
    StoreError
        When ``out`` is not a finished, intact run directory, or ``x`` is not one of its keys.
    """
    run = read_run(out)
    allowed = ["columns", "snr_db", *run.key_columns()]
    if x not in allowed:
        raise StoreError(f"--x = {x!r}: must be one of this run's keys: {', '.join(allowed)}")
    summary, differences = run.table(SUMMARY), run.table(DIFFERENCES)
    figures, left_out = _figures(run, summary, differences, x)
    with locked(run, command):
        for note in left_out if warn is not None else ():
            warn(note)
        claim_outputs(run, dict.fromkeys(_names(figures)))
        try:
            return _draw_all(run.root, figures, LocalBackend(jobs, len(figures)))
        except BaseException:
            # the pages are drawn on workers: once they are stopped, nothing writes, and
            # what an interrupt left half-written goes now, not at the next command
            stop_workers()
            remove_temporaries(run.root, _names(figures))
            raise


def verify(out: Path, ratio: float = 0.5,
           command: str | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Judge the Note's claims on a finished run's tables; writes ``claims.csv`` beside them.

    Returns
    -------
    (claims, verdicts) : DataFrame, DataFrame
        Every claim part per SNR and mode, and one verdict line per claim.

    Raises
    ------
    StoreError
        When ``out`` is not a finished, intact run directory, or its study does not compare
        ERA with MSTD (NExT-ERA with NExT-MSTD on ambient records: :func:`bench.claims.pair`).
    """
    from . import claims

    run = read_run(out)
    est = run.config.get("estimate", {})
    methods, reference = est.get("methods", []), est.get("reference")
    which = claims.pair(methods, reference)
    if which is None:
        ambient = run.config.get("signal", {}).get("excitation") == "ambient"
        method, ref = claims.PAIRS["ambient" if ambient else "impulse"]
        raise StoreError(f"{run.root}: the Note's claims are about {method} - {ref}"
                         f"{' (ambient records)' if ambient else ''}, but this run's methods are "
                         f"{methods} with reference {reference!r}: run both with "
                         f"reference = {ref!r}")
    judged = claims.judge(run.config, run.table(SUMMARY, claims.COLUMNS["summary"]),
                          run.table(DIFFERENCES, claims.COLUMNS["differences"]),
                          run.table(TRENDS), ratio=ratio)
    with locked(run, command):
        claim_outputs(run, {CLAIMS: len(judged)})
        write_csv(run.root / CLAIMS, judged)
    snrs = run.config["sweep"]["snr_db"]
    return judged, claims.verdicts(judged, snrs[0] if snrs else None, which)


__all__ = ["FIGURES", "OUTPUTS", "BackendError", "Reporter", "RunOutcome", "check_run_directory",
           "figure_names", "make_backend", "outputs", "render", "run_study", "verify"]
