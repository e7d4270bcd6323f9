"""The leaderboard: every available estimator on a shipped suite of scenarios.

Each scenario is a study config in ``configs/suite/`` (one SNR, one column count, 200
realisations). Nine are free decays (``[signal] excitation = "impulse"``): the Note's case, close
modes, well-separated modes, high damping, a short record, AR(1) noise, 0 dB, three modes and a
2 x 2 MIMO record; six are ambient records (``"ambient"``): the Note's two modes under one white
force, close modes, a three-storey shear frame seen at its three floors, a short record of few
cycles, -10 dB and high damping. :func:`run_suite` runs each with every estimator that applies
(built-in, installed peers, entry points and the plugins given), each scenario into a run
directory of its own (so an interrupted suite resumes), and :func:`leaderboard` reduces the runs
to one table: per (scenario, method, mode), the rates of failure, misidentification and
resolution, bias and RMS error of the damping ratio over sqrt(CRB) (where the bound is
informative) and the estimator's speed, with a status. An estimator that does not handle a
scenario (a SISO-only estimator on the MIMO record, an estimator of impulse responses on an
ambient record) is listed as not applicable, not dropped. :func:`rankings` ranks the estimators
of each family of records on the cells they all scored, never across families.
"""

from __future__ import annotations

import contextlib
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .config import parse_config
from .errors import UserError
from .methods import BUILTINS, Method, catalogue, ignored_entry_points, plugin
from .stats import t_critical, wilson_interval
from .store import LOCK, SUMMARY, TIMING, read_run

#: The scenarios, in the leaderboard's order (files ``<name>.toml`` of the suite directory).
SCENARIOS = ("note", "close-modes", "separated", "high-damping", "short-record", "ar1-noise",
             "low-snr", "three-modes", "mimo", "ambient-note", "ambient-close-modes",
             "ambient-shear-frame", "ambient-short-record", "ambient-low-snr",
             "ambient-high-damping")
#: leaderboard.csv's columns, in order.
COLUMNS = ["scenario", "method", "mode", "kind", "status", "realisations", "failure_rate",
           "misidentified_rate", "resolution_rate", "resolution_rate_ci_low",
           "resolution_rate_ci_high", "bias_over_crb", "rms_over_crb", "rms_over_crb_ci_low",
           "rms_over_crb_ci_high", "frequency_rms_over_crb", "estimates_per_second",
           "computed_with", "excitation"]
#: The ratios to sqrt(CRB), left empty where the bound is uninformative.
RATIOS = ["bias_over_crb", "rms_over_crb", "rms_over_crb_ci_low", "rms_over_crb_ci_high",
          "frequency_rms_over_crb"]
#: A row's status, in the order of precedence a heatmap cell (all of a scenario's modes) takes;
#: an estimator is not applicable to a scenario for want of a MIMO form, or because it takes
#: the records of the other family (:func:`not_applicable`).
NOT_APPLICABLE = "not applicable: no MIMO form"
UNINFORMATIVE = "bound uninformative"
ALL_FAILED = "all failed"
MISIDENTIFIED = "mostly misidentified"
OK = "ok"
STATUSES = (NOT_APPLICABLE, UNINFORMATIVE, ALL_FAILED, MISIDENTIFIED, OK)
#: The status of an estimator that does not take a scenario's family of records, by family.
NO_FORM = {"impulse": "not applicable: no impulse form", "ambient": "not applicable: no ambient form"}

#: What a suite directory holds besides its scenarios' run directories.
SUITE_FILES = ("leaderboard.csv", "leaderboard.png", "leaderboard.pdf", "suite.json", LOCK)


def not_applicable(status) -> bool:
    """Whether a status says the estimator does not apply to the scenario (any reason)."""
    return isinstance(status, str) and status.startswith("not applicable")


def row_status(realisations: int, misidentified: int, resolved: int, informative: bool) -> str:
    """A leaderboard row's status (:data:`STATUSES`).

    ``bound uninformative`` where the scenario's bound cannot be compared with an RMS error
    (:func:`bench.stats.bound_informative`: the record does not resolve the mode at the bound's
    own accuracy), whatever the estimator; else ``mostly misidentified`` where more than half
    the realisations paired the mode with a pole outside its gate; else ``all failed`` where
    none resolved it; else ``ok``.
    """
    if not informative:
        return UNINFORMATIVE
    if 2 * misidentified > realisations:
        return MISIDENTIFIED
    if resolved == 0:
        return ALL_FAILED
    return OK


def scenario_docs(directory: Path) -> dict[str, dict]:
    """The suite's config documents, by scenario name.

    Raises
    ------
    UserError
        When the directory lacks a scenario file or one is not valid TOML.
    """
    docs = {}
    for name in SCENARIOS:
        path = Path(directory) / f"{name}.toml"
        try:
            docs[name] = tomllib.loads(path.read_text(encoding="utf-8-sig"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise UserError(f"{path}: the suite's scenario cannot be read "
                            f"({exc.__class__.__name__}: {exc})") from None
    return docs


def contenders(plugins: Mapping[str, str] | None = None, base: Path | None = None,
               names: list[str] | None = None) -> tuple[list[Method], list[str]]:
    """The estimators the suite runs, and warnings about those it leaves out.

    Every available estimator, or ``names`` (each checked, an unavailable one refused with the
    reason); the ``plugins`` given (``--plugin``, files relative to ``base``) must load. The
    warnings name each installed entry point that does not load or that takes a reserved name.

    Raises
    ------
    UserError
        For a plugin that does not load, or a name in ``names`` that is unknown or unavailable.
    """
    base = Path.cwd() if base is None else Path(base)
    for n, spec in (plugins or {}).items():
        if n in BUILTINS:
            raise UserError(f"--plugin {n}={spec}: {n!r} is a built-in estimator; give the "
                            "plugin another name")
    given = {n: plugin(n, spec, base, what=f"--plugin {n}") for n, spec in (plugins or {}).items()}
    rows = catalogue(None, base)
    by_name = {r.name: r.method for r in rows if r.method is not None and r.name not in given}
    by_name.update(given)
    why = {r.name: r.status for r in rows if r.method is None and r.name not in given}
    if names:
        missing = [n for n in names if n not in by_name]
        if missing:
            raise UserError("--methods: " + "; ".join(
                f"{n!r} is not available ({why[n]})" if n in why else f"{n!r} is unknown"
                for n in missing) + f"; available: {', '.join(by_name)} (see mstd-bench methods)")
        return [by_name[n] for n in names], ignored_entry_points()
    notes = [*ignored_entry_points(), *(f"{r.name!r} is left out: {r.status}" for r in rows
                                        if r.method is None and r.kind == "entry point")]
    return list(by_name.values()), notes


def for_scenarios(methods: list[Method], docs) -> list[Method]:
    """``methods`` that take the records of at least one of the scenario configs ``docs``.

    An estimator of a family (``[signal] excitation``) that no scenario has would add only
    not-applicable rows to the leaderboard.
    """
    families = {doc.get("signal", {}).get("excitation", "impulse") for doc in docs}
    return [m for m in methods if families & set(m.excitations)]


def study(doc: dict, methods: list[Method], plugins: Mapping[str, str], source: str):
    """A scenario's config with the given estimators (those that apply), and those left out.

    The config is ``None`` where none applies (a MIMO scenario and single-channel estimators
    only): the scenario is not run, and the leaderboard lists every estimator as not applicable.
    """
    sig = doc.get("signal", {})
    excitation = sig.get("excitation", "impulse")
    mimo = excitation == "impulse" and sig.get("outputs", 1) * sig.get("inputs", 1) > 1
    applies = [m for m in methods if (m.mimo or not mimo) and excitation in m.excitations]
    if not applies:
        return None, list(methods)
    names = [m.name for m in applies]
    est = dict(doc.get("estimate", {}))
    est["methods"] = names
    est["reference"] = next((n for n in ("mstd", "next-mstd") if n in names), names[0])
    used = {n: plugins[n] for n in names if n in plugins}
    if used:
        est["plugins"] = used
    return parse_config({**doc, "estimate": est}, source), [m for m in methods
                                                             if m not in applies]


def _speed(timing: pd.DataFrame, method: str) -> tuple[float, str]:
    for r in timing.itertuples():
        parts = str(r.methods).split()
        if method in parts:
            return float(r.records_per_second), " ".join(p for p in parts if p != method)
    return np.nan, ""


def leaderboard(runs: Mapping[str, Path], methods: list[Method],
                skipped: Mapping[str, list[Method]],
                excitations: Mapping[str, str] | None = None) -> pd.DataFrame:
    """One row per (scenario, method, mode) from the scenarios' finished runs.

    ``failure_rate`` (no pole), ``misidentified_rate`` (a pole outside the mode's gate) and
    ``resolution_rate`` (the rest, with its 95 % Wilson interval) are over all realisations;
    the ratios over the resolved ones: ``rms_over_crb`` is the run's ``efficiency_damping``
    with its 95 % interval ``(rms +- t se_rms) / crb`` (:func:`bench.stats.t_critical`),
    ``bias_over_crb = bias_damping / crb_damping``, ``frequency_rms_over_crb`` the run's
    ``efficiency_frequency_hz``; they are empty where the bound is uninformative (the status
    says so, :func:`row_status`). ``estimates_per_second`` is the records per second of the
    computation that produced the method's estimates on one worker (``computed_with`` names
    the methods that shared it). Counts (``mode``, ``realisations``) are integers; a not
    applicable row has mode 0 and no realisations, and its status says why: the estimator
    does not take the scenario's family of records (:data:`NO_FORM`), or it has no MIMO form.
    ``excitation`` is the scenario's family of records, ``impulse`` or ``ambient``: from the
    scenario's run, else from ``excitations`` (scenario -> family; default impulse).
    """
    rows = []
    kinds = {m.name: m.kind for m in methods}
    excitations = dict(excitations or {})
    for scenario in dict.fromkeys([*runs, *skipped]):
        summary = timing = pd.DataFrame(columns=["method"])
        if scenario in runs:
            run = read_run(runs[scenario])
            summary, timing = run.table(SUMMARY), run.table(TIMING)
            excitations[scenario] = run.config["signal"].get("excitation", "impulse")
        family = excitations.get(scenario, "impulse")
        for method in dict.fromkeys(summary.method):
            speed, shared = _speed(timing, method)
            for r in summary[summary.method == method].itertuples():
                # a run written before misidentifications were counted has none
                wrong = int(getattr(r, "misidentified", 0))
                informative = bool(getattr(r, "bound_informative", 1))
                n = int(r.realisations - r.failures - wrong)
                t = float(t_critical(n))
                row = {
                    "scenario": scenario, "method": method,
                    "kind": kinds.get(method, "built-in" if method in BUILTINS else "external"),
                    "mode": int(r.mode),
                    "status": row_status(int(r.realisations), wrong, n, informative),
                    "realisations": int(r.realisations),
                    "failure_rate": r.failures / r.realisations,
                    "misidentified_rate": wrong / r.realisations,
                    "resolution_rate": n / r.realisations,
                    "bias_over_crb": r.bias_damping / r.crb_damping,
                    "rms_over_crb": r.efficiency_damping,
                    "rms_over_crb_ci_low": (r.rms_damping - t * r.se_rms_damping) / r.crb_damping,
                    "rms_over_crb_ci_high": (r.rms_damping + t * r.se_rms_damping)
                    / r.crb_damping,
                    "frequency_rms_over_crb": r.efficiency_frequency_hz,
                    "estimates_per_second": speed, "computed_with": shared,
                    "excitation": family}
                row["resolution_rate_ci_low"], row["resolution_rate_ci_high"] = (
                    float(v) for v in wilson_interval(n, r.realisations))
                if not informative:
                    row.update(dict.fromkeys(RATIOS, np.nan))
                rows.append(row)
        for m in skipped.get(scenario, []):
            why = NOT_APPLICABLE if family in m.excitations else NO_FORM[family]
            rows.append({"scenario": scenario, "method": m.name, "kind": m.kind, "mode": 0,
                         "status": why, "computed_with": "", "excitation": family})
    board = pd.DataFrame(rows, columns=COLUMNS)
    return board.astype({"mode": "int64", "realisations": "Int64"})


#: The heatmap's colours of the states that have no ratio (tab10's, told apart in grey too).
_STATE_COLOURS = {NOT_APPLICABLE: "white", UNINFORMATIVE: "#c7c7c7", ALL_FAILED: "#1f1f1f",
                  MISIDENTIFIED: "#9467bd"}
_STATE_LABELS = {NOT_APPLICABLE: "n/a", UNINFORMATIVE: "bound\nuninformative",
                 ALL_FAILED: "all failed", MISIDENTIFIED: "mostly\nmisidentified"}


def cell_states(board: pd.DataFrame) -> pd.DataFrame:
    """One row per (method, scenario): the heatmap cell's state and value.

    The state is the first of :data:`STATUSES` that any of the scenario's modes has (a cell is
    ``ok`` only when every mode is; every not-applicable status counts as
    :data:`NOT_APPLICABLE`); ``value`` is the RMS ratio averaged over the modes for an
    ``ok`` cell; ``unresolved`` the worst mode's failure plus misidentification rate.
    """
    out = []
    for (method, scenario), sel in board.groupby(["method", "scenario"], sort=False):
        status = sel.status.where(~sel.status.map(not_applicable), NOT_APPLICABLE)
        state = next(s for s in STATUSES if (status == s).any())
        value = float(sel.rms_over_crb.mean()) if state == OK else np.nan
        unresolved = (sel.failure_rate + sel.misidentified_rate).max()
        out.append({"method": method, "scenario": scenario, "state": state, "value": value,
                    "unresolved": float(unresolved) if pd.notna(unresolved) else 0.0})
    return pd.DataFrame(out, columns=["method", "scenario", "state", "value", "unresolved"])


#: A method is ranked where it is ``ok`` on at least this share of the cells of the method ``ok``
#: on most (:func:`ranking`).
RANK_SHARE = 0.5


def ranking(board: pd.DataFrame) -> tuple[pd.Series, int]:
    """Each estimator's median ``rms_over_crb`` over the cells every ranked estimator scored.

    A cell is a (scenario, mode) whose row is ``ok`` for every ranked method, so that the
    medians are over the same cells (a method not applicable to a scenario, or with a bound
    uninformative there, would otherwise be ranked on an easier set). A method ``ok`` on fewer
    than :data:`RANK_SHARE` of the cells of the method ``ok`` on most (one that resolves no
    mode anywhere, or most modes nowhere) cannot be ranked and is not let shrink the common set
    to the few cells it scored: its median is NaN, listed last. Returns the medians, best
    first, and the number of cells. A leaderboard of both families has no common cell (no
    built-in estimator takes both): :func:`rankings` ranks each family apart.
    """
    ok = board[board.status == OK]
    counts = ok.groupby("method").size()
    ok = ok[ok.method.isin(counts.index[counts >= RANK_SHARE * counts.max()])]
    ranked = ok.method.nunique()
    scored = ok.groupby(["scenario", "mode"]).method.nunique()
    cells = scored[scored == ranked].index
    shared = ok.set_index(["scenario", "mode"]).loc[cells] if len(cells) else ok.iloc[:0]
    medians = shared.groupby("method").rms_over_crb.median()
    unranked = [m for m in dict.fromkeys(board.method) if m not in medians.index]
    return pd.concat([medians.sort_values(), pd.Series(np.nan, index=unranked)]).rename(
        "rms_over_crb"), len(cells)


def _families(board: pd.DataFrame) -> pd.Series:
    """Each leaderboard row's family of records (impulse where a leaderboard has no column)."""
    return board.excitation.fillna("impulse") if "excitation" in board else \
        pd.Series("impulse", index=board.index)


def ok_cells(board: pd.DataFrame, family: str) -> pd.Series:
    """The number of ``ok`` (scenario, mode) cells of each method on ``family``'s scenarios.

    ``attrs["cells"]`` holds the number of the family's cells any method scored.
    """
    ok = board[(_families(board) == family) & (board.status == OK)]
    counts = ok.groupby("method").size()
    counts.attrs["cells"] = len(ok.groupby(["scenario", "mode"]))
    return counts


def rankings(board: pd.DataFrame) -> dict[str, tuple[pd.Series, int]]:
    """:func:`ranking` within each family of records, impulse first: family -> (medians, cells).

    A family's leaderboard is the rows of its scenarios (column ``excitation``; impulse where
    a leaderboard has none) of the estimators that take its records (those not listed
    ``not applicable: no <family> form`` there), so an estimator of ambient records is never
    ranked against estimators of impulse responses, and each is ranked on the cells every
    estimator of its family scored. A family no estimator takes is left out.
    """
    family = _families(board)
    out = {}
    for name in sorted(family.unique(), key=lambda f: (f != "impulse", f)):
        sel = board[family == name]
        other = sel.status == NO_FORM.get(name)
        sel = sel[~sel.method.isin(set(sel.method[other]) - set(sel.method[~other]))]
        if not sel.empty:
            out[name] = ranking(sel)
    return out


def heatmap(board: pd.DataFrame, title: str | None = None):
    """RMS damping error over sqrt(CRB), averaged over modes: estimators by scenarios.

    A cell whose modes are all ``ok`` is coloured by its ratio on a logarithmic scale on which
    1 (efficient) is the best colour and the colour darkens as the ratio grows; a ratio below 1
    (Monte Carlo scatter about an efficient estimator) takes the colour of 1. The other states
    (:func:`cell_states`) have colours of their own, named in the cell and in the legend: not
    applicable, bound uninformative, all failed, mostly misidentified. A cell names the worst
    mode's rate of unresolved realisations (failed or misidentified) where any were. A dark
    line parts the scenarios of one family of records (``excitation``) from the next.
    """
    from matplotlib.colors import LogNorm, to_rgba
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    cells = cell_states(board).set_index(["method", "scenario"])
    scenarios = list(dict.fromkeys(board.scenario))
    methods = list(dict.fromkeys(board.method))
    fig = Figure(figsize=(1.6 + 1.05 * len(scenarios), 2.2 + 0.45 * len(methods)),
                 layout="constrained")
    ax = fig.subplots()
    values = cells.value[np.isfinite(cells.value)]
    top = max(10.0, float(values.max())) if len(values) else 10.0
    norm = LogNorm(vmin=1.0, vmax=top, clip=True)
    cmap = _efficiency_cmap()
    rgba = np.ones((len(methods), len(scenarios), 4))
    for i, m in enumerate(methods):
        for j, s in enumerate(scenarios):
            c = cells.loc[(m, s)] if (m, s) in cells.index else None
            if c is None:
                continue
            rgba[i, j] = (cmap(norm(max(c.value, 1.0))) if c.state == OK
                          else to_rgba(_STATE_COLOURS[c.state]))
    ax.imshow(rgba, aspect="auto")
    for i, m in enumerate(methods):
        for j, s in enumerate(scenarios):
            if (m, s) not in cells.index:
                continue
            c = cells.loc[(m, s)]
            if c.state == OK:
                text = f"{c.value:.3g}"
                dark = norm(max(c.value, 1.0)) > 0.55
            else:
                text = _STATE_LABELS[c.state]
                dark = c.state in (ALL_FAILED, MISIDENTIFIED)
            if c.unresolved > 0 and c.state != NOT_APPLICABLE:
                pct = 100 * c.unresolved
                text += f"\n{pct:.0f}% unres." if pct >= 1 else f"\n{pct:.1g}% unres."
            ax.text(j, i, text, ha="center", va="center", fontsize=6.5,
                    color="white" if dark else "black")
    ax.set_xticks(range(len(scenarios)), scenarios, rotation=30, ha="right", fontsize=8)
    ax.set_yticks(range(len(methods)), methods, fontsize=8)
    ax.set_xticks(np.arange(len(scenarios) + 1) - 0.5, minor=True)
    ax.set_yticks(np.arange(len(methods) + 1) - 0.5, minor=True)
    ax.grid(which="minor", color="0.6", linewidth=0.5)
    if "excitation" in board:  # a darker line between the families of records
        family = board.drop_duplicates("scenario").set_index("scenario").excitation
        for j in range(1, len(scenarios)):
            if family.get(scenarios[j]) != family.get(scenarios[j - 1]):
                ax.axvline(j - 0.5, color="0.1", linewidth=1.5)
    ax.tick_params(which="minor", length=0)
    from matplotlib.cm import ScalarMappable

    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax,
                 label="RMS damping error / sqrt(CRB)\n(mean over modes; 1 = efficient)")
    handles = [Patch(facecolor=_STATE_COLOURS[s], edgecolor="0.4",
                     label=_STATE_LABELS[s].replace("\n", " ")) for s in STATUSES if s != OK]
    fig.legend(handles=handles, loc="outside lower center", ncols=4, fontsize=7, frameon=False)
    ax.set_title(title or "RMS damping error over the Cramér–Rao bound (lighter is better; "
                 "unres.: the worst mode's failed or misidentified realisations)", fontsize=9)
    return fig


def _efficiency_cmap():
    """A sequential map from pale green (1, efficient) through yellow to dark red (far off)."""
    from matplotlib.colors import LinearSegmentedColormap

    return LinearSegmentedColormap.from_list(
        "efficiency", ["#e5f5e0", "#a1d99b", "#fee08b", "#fc8d59", "#d73027", "#67000d"])


__all__ = ["COLUMNS", "NO_FORM", "SCENARIOS", "STATUSES", "cell_states", "contenders",
           "for_scenarios", "heatmap", "leaderboard", "not_applicable", "ranking", "rankings",
           "row_status", "scenario_docs", "study"]


@dataclass(frozen=True)
class SuiteOutcome:
    """What :func:`run_suite` did.

    Attributes
    ----------
    root : Path
        The suite directory.
    runs : dict
        Scenario name -> its run directory, for each scenario run.
    contenders : list of Method
        The estimators.
    board : DataFrame
        The leaderboard written.
    """

    root: Path
    runs: dict[str, Path]
    contenders: list[Method]
    board: pd.DataFrame


def _no_progress(_name: str):
    return contextlib.nullcontext(None)


def run_suite(root: Path, scenarios: Path, *, methods: list[str] | None = None,
              plugins: Mapping[str, str] | None = None, realisations: int | None = None,
              jobs: int | None = None, force: bool = False, command: str | None = None,
              working: Callable[[str], contextlib.AbstractContextManager] = _no_progress,
              warn: Callable[[str], None] = lambda _msg: None) -> SuiteOutcome:
    """Run every scenario of ``scenarios`` with every estimator that applies, and rank them.

    Writes ``root/<scenario>/`` (a run directory each, which resumes), ``leaderboard.csv``
    (:func:`leaderboard`), its heatmap and ``suite.json`` (command, scenarios, estimators'
    identities, versions, git state), holding ``root``'s lock throughout, as a run holds its
    directory's.

    Parameters
    ----------
    root : Path
        The suite directory: new, or one holding only a suite's files.
    scenarios : Path
        The directory of the scenario configs (``<name>.toml`` of :data:`SCENARIOS`).
    methods : list of str, optional
        The estimators to run (default: every available one that takes the records of one of
        the scenarios: `[signal] excitation`).
    plugins : mapping, optional
        Plugin estimators, name -> ``module:function`` or ``file.py:function`` (files from the
        current directory).
    realisations, jobs : int, optional
        Overrides of every scenario's ``sweep.realisations`` and ``run.jobs``.
    force : bool
        Replace scenario runs of another study (other estimators, realisations).
    command : str, optional
        The command line, for the provenance records and the lock.
    working : callable
        ``working(name)`` is the context a scenario runs in; it yields the run's
        :class:`bench.pipeline.Reporter` (or ``None``).
    warn : callable
        Called with each warning (an estimator that cannot be loaded, say).

    Raises
    ------
    bench.errors.UserError
        Before anything is written: a bad suite directory, scenario or estimator, or a scenario
        directory holding another study's run without ``force``.
    """
    from .files import atomic_text, claim_directory
    from .jsonout import dumps
    from .pipeline import check_run_directory, run_study
    from .plotting import save
    from .store import RunLock, git_state, versions, write_csv

    root = Path(root)
    claim_directory(root, {*SCENARIOS, *SUITE_FILES}, "a suite's")
    plugins = dict(plugins or {})
    docs = scenario_docs(scenarios)
    chosen, notes = contenders(plugins, Path.cwd(), methods)
    for note in notes:
        warn(note)
    if not methods:  # every estimator: one of a family no scenario has would be all n/a rows
        chosen = for_scenarios(chosen, docs.values())
    # files resolved here, from the current directory, not from the scenarios' folder
    plugins = {m.name: m.target for m in chosen if m.name in plugins}
    studies = {}
    for name, doc in docs.items():
        if realisations is not None:
            doc = {**doc, "sweep": {**doc["sweep"], "realisations": realisations}}
        if jobs is not None:
            doc = {**doc, "run": {**doc.get("run", {}), "jobs": jobs}}
        studies[name] = study(doc, chosen, plugins, str(scenarios / f"{name}.toml"))
    # every scenario's run directory is checked before any is written: a scenario run of
    # another study (other estimators, realisations) is replaced only with --force
    for name, (config, _) in studies.items():
        if config is not None:
            check_run_directory(config, root / name, force=force, figures=False)
    root.mkdir(parents=True, exist_ok=True)
    lock = RunLock(root, command)
    try:
        runs, skipped = {}, {}
        for name, (config, left_out) in studies.items():
            skipped[name] = left_out
            if config is None:  # no chosen estimator applies to this scenario
                continue
            with working(name) as progress:
                # the leaderboard is the suite's figure: `mstd-bench plot` draws a scenario's
                run_study(config, root / name, force=force, command=command, reporter=progress,
                          figures=False)
            runs[name] = root / name
        board = leaderboard(runs, chosen, skipped, {
            name: doc.get("signal", {}).get("excitation", "impulse") for name, doc in docs.items()})
        write_csv(root / "leaderboard.csv", board)
        save(heatmap(board), root / "leaderboard")
        atomic_text(root / "suite.json", dumps(
            {"command": command, "scenarios": list(studies),
             "methods": [m.identity() for m in chosen], "versions": versions(),
             "git": git_state()}, indent=2) + "\n")
    finally:
        lock.release()
    return SuiteOutcome(root, runs, chosen, board)
