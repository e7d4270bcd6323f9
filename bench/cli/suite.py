"""``suite``: the leaderboard, every available estimator on the scenarios (:func:`bench.suite.run_suite`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ..errors import UserError
from .base import command, command_line, out_path, warn
from .progress import working


@command
def suite(
    out: Annotated[str | None, typer.Option(
        metavar="DIR", help="Directory of the suite: a run directory per scenario, leaderboard.csv and its "
        "figure (default: results/suite).", show_default=False)] = None,
    methods: Annotated[str | None, typer.Option(
        metavar="A,B", help="Comma-separated estimators to run (default: every available one; see "
        "mstd-bench methods).", show_default=False)] = None,
    plugin: Annotated[list[str] | None, typer.Option(
        metavar="NAME=SPEC",
        help="A plugin estimator NAME=module:function or NAME=file.py:function (repeatable).",
        show_default=False)] = None,
    realisations: Annotated[int | None, typer.Option(
        metavar="N", min=1, help="Override every scenario's realisations (200).", show_default=False)] = None,
    jobs: Annotated[int | None, typer.Option(metavar="N", min=1, help="Worker processes.",
                                             show_default=False)] = None,
    scenarios: Annotated[Path | None, typer.Option(
        metavar="DIR", help="Directory of the scenario configs (default: the shipped suite).",
        show_default=False)] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress or summary.")] = False,
    force: Annotated[bool, typer.Option(
        help="Replace scenario runs of another study (e.g. other estimators).")] = False,
) -> None:
    """The leaderboard: every available estimator on the shipped suite of scenarios.

    Writes one run directory per scenario and leaderboard.csv (scenario, method, mode: status,
    failure, misidentification and resolution rates, bias and RMS error over sqrt(CRB) where the
    bound is informative, estimates per second, the scenario's excitation) with a heatmap
    figure; prints each family's ranking (impulse, ambient records) on its common cells.
    """
    from ..suite import run_suite

    plugins = {}
    for spec in plugin or []:
        name, sep, target = spec.partition("=")
        if not sep or not name.strip() or not target.strip():
            raise UserError(f"--plugin = {spec!r}: expected NAME=module:function or "
                            "NAME=file.py:function")
        plugins[name.strip()] = target.strip()
    root = out_path(out, Path("results/suite"))
    names = None
    if methods is not None:
        names = [m.strip() for m in methods.split(",")]
        if not any(names):
            raise UserError(f"--methods = {methods!r}: names no method")
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise UserError(f"--methods = {methods!r}: {', '.join(repeated)} named twice")
    if scenarios is None:
        from ..shipped import config_dir

        scenarios = config_dir() / "suite"
    done = run_suite(root, scenarios, methods=names, plugins=plugins, realisations=realisations,
                     jobs=jobs, force=force, command=command_line(), warn=warn,
                     working=lambda name: working(f"suite {name}", quiet, root,
                                                  "scenarios and work are"))
    if not quiet:
        from ..suite import ok_cells, rankings

        typer.echo(f"{len(done.runs)} scenarios x {len(done.contenders)} estimators -> {root}")
        for family, (best, cells) in rankings(done.board).items():
            typer.echo(f"{family} records: median RMS / sqrt(CRB) over the {cells} (scenario, "
                       f"mode) cells every {family} estimator scored")
            scored = ok_cells(done.board, family)
            for m, v in best.items():
                typer.echo(f"  {m:14} {v:.3g}" if v == v else
                           f"  {m:14} not ranked: ok on {scored.get(m, 0)} of "
                           f"{scored.attrs['cells']} cells")
