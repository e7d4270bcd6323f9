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


@app.command()
def verify(
    run_dir: Annotated[Path, typer.Argument(help="A finished run directory.")],
    ratio: Annotated[float, typer.Option(min=0.0, help="C4: largest |difference| / RMS error "
                                         "that counts as small.")] = 0.5,
) -> None:
    """Judge the Note's claims C1-C4 on a run's tables; print them and write claims.csv.

    Exit 0 whatever the verdicts (they are findings, not errors); 2 on a bad run directory.
    """
    from .pipeline import verify as _verify

    try:
        judged, summary = _verify(run_dir, ratio=ratio)
    except (StoreError, ValueError, KeyError) as exc:
        raise _fail(str(exc)) from None
    typer.echo(f"{'claim':6} {'verdict':10} statement")
    for r in summary.itertuples():
        typer.echo(f"{r.claim:6} {r.verdict:10} {r.text}")
    typer.echo("")
    typer.echo(f"{'claim':5} {'SNR':>5} {'mode':>4} {'verdict':10} {'estimate':>11} "
               f"{'95% interval':>25}  part / statistic")
    for r in judged.itertuples():
        snr = "" if r.snr_db != r.snr_db else f"{r.snr_db:g}"
        typer.echo(f"{r.claim:5} {snr:>5} {r.mode:>4} {r.verdict:10} {r.estimate:11.3e} "
                   f"[{r.ci_low:11.3e}, {r.ci_high:11.3e}]  {r.part}; {r.statistic}")
    typer.echo(f"\nwritten: {run_dir / 'claims.csv'}")


@app.command()
def compare(
    run_dir: Annotated[Path, typer.Argument(help="The run to check.")],
    baseline: Annotated[Path, typer.Argument(help="The baseline run directory.")],
    z: Annotated[float, typer.Option(min=0.0, help="Largest |z| accepted.")] = 4.0,
) -> None:
    """Gate on bias figures: z-scores of each summary statistic against a baseline run.

    Exit 0 when every |z| <= --z, 1 listing the rows that are not, 2 when the runs are not
    comparable (grids, signal or order differ) or a directory is not a finished run.
    """
    import json

    import pandas as pd

    from .compare import Mismatch, check_comparable
    from .compare import compare as _compare

    try:
        frames, manifests = [], []
        for d in (run_dir, baseline):
            for name in ("summary.csv", "manifest.json"):
                if not (d / name).exists():
                    raise Mismatch(f"{d / name} not found: is {d} a finished run directory?")
            frames.append(pd.read_csv(d / "summary.csv"))
            manifests.append(json.loads((d / "manifest.json").read_text(encoding="utf-8")))
        check_comparable(*manifests)
        table = _compare(frames[0], frames[1], z_max=z)
    except (Mismatch, ValueError) as exc:
        raise _fail(str(exc)) from None
    bad = table[~table.ok]
    typer.echo(f"compared {len(table)} statistics ({len(table) // 4} grid rows); "
               f"largest |z| = {table.z.abs().max():.2f}; limit {z:g}")
    if len(bad):
        typer.echo(f"{len(bad)} outside the limit:")
        for r in bad.itertuples():
            typer.echo(f"  snr_db={r.snr_db:g} columns={r.columns} method={r.method} "
                       f"mode={r.mode} {r.statistic}: run {r.run:.6g}, baseline "
                       f"{r.baseline:.6g}, z = {r.z:.2f}")
        raise typer.Exit(1)


def main() -> None:
    """Console-script entry point."""
    app()
