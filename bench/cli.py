"""Command-line interface (typer): thin wrappers that parse, call, report and set the exit code.

Exit codes: 0 success; 2 bad input (config, option, data or run directory), with one message
naming the field and the value and no traceback; 130 interrupted (re-run to resume).
"""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import Annotated

import typer

from .config import ConfigError, load_config
from .store import StoreError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Monte Carlo benchmark of time-domain modal estimators: ERA versus MSTD.",
)


def _fail(message: str, code: int = 2) -> typer.Exit:
    typer.echo(f"mstd-bench: error: {message}", err=True)
    return typer.Exit(code)


def _run(config_path: Path, out: Path | None, jobs: int | None, realisations: int | None,
         seed: int | None, quiet: bool, force: bool) -> None:
    from .pipeline import run_study  # heavy imports only when a run is asked for

    try:
        config = load_config(
            config_path,
            {"sweep.realisations": realisations, "sweep.seed": seed, "run.jobs": jobs},
        )
    except ConfigError as exc:
        raise _fail(str(exc)) from None
    out = out if out is not None else Path("results") / config.name
    show = not quiet and sys.stderr.isatty()
    bar = None

    def start(n: int) -> None:
        nonlocal bar
        if show and n:
            bar = typer.progressbar(length=n, label=f"{config.name}", file=sys.stderr)
            bar.__enter__()

    def step(k: int) -> None:
        if bar is not None:
            bar.update(k)

    try:
        outcome = run_study(
            config, out, jobs=config.run.jobs, force=force,
            command=shlex.join(["mstd-bench", *sys.argv[1:]]),
            on_start=start, on_progress=step,
        )
    except StoreError as exc:
        raise _fail(str(exc)) from None
    except KeyboardInterrupt:
        raise _fail(
            f"interrupted; finished work is kept in {out}: re-run the same command to resume",
            130,
        ) from None
    finally:
        if bar is not None:
            bar.__exit__(None, None, None)
    if not quiet:
        resumed = f", {outcome.resumed} resumed" if outcome.resumed else ""
        typer.echo(f"{config.name}: {outcome.units} work units{resumed} -> {out}")
        if outcome.failures:
            typer.echo(
                f"warning: {outcome.failures} of {outcome.estimates} mode estimates failed "
                "(no pole paired with the mode); see the 'failures' column of summary.csv",
                err=True,
            )


@app.command()
def run(
    config: Annotated[Path, typer.Argument(help="Study config (TOML), e.g. configs/fig1.toml.")],
    out: Annotated[Path | None, typer.Option(help="Run directory [default: results/<name>].")] = None,
    jobs: Annotated[int | None, typer.Option(min=1, help="Worker processes [default: config].")] = None,
    realisations: Annotated[
        int | None, typer.Option(min=1, help="Override sweep.realisations.")] = None,
    seed: Annotated[int | None, typer.Option(min=0, help="Override sweep.seed.")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar or summary.")] = False,
    force: Annotated[bool, typer.Option(help="Discard what the run directory holds.")] = False,
) -> None:
    """Run a Monte Carlo study: tables, manifest and figures into the run directory.

    Re-running the same command resumes: finished work units are kept.
    """
    _run(config, out, jobs, realisations, seed, quiet, force)


@app.command()
def reproduce(
    jobs: Annotated[int | None, typer.Option(min=1, help="Worker processes.")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q")] = False,
    force: Annotated[bool, typer.Option(help="Discard what results/fig1 holds.")] = False,
) -> None:
    """The main job: the Note's Fig. 1 study (configs/fig1.toml) into results/fig1/."""
    path = Path("configs/fig1.toml")
    if not path.exists():
        raise _fail(f"{path} not found: run from the repository root")
    _run(path, Path("results/fig1"), jobs, None, None, quiet, force)


@app.command()
def plot(run_dir: Annotated[Path, typer.Argument(help="A finished run directory.")]) -> None:
    """Re-render a run's figures from its tables."""
    from .pipeline import render

    try:
        for p in render(run_dir):
            typer.echo(str(p))
    except (StoreError, ValueError, KeyError) as exc:
        raise _fail(str(exc)) from None


def main() -> None:
    """Console-script entry point."""
    app()
