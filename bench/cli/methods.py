"""``methods``: every estimator available (:func:`bench.methods.catalogue`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .base import TextOrJson, command, config_path, warn


def _records(method) -> str:
    """The families of records an estimator takes, as the listing names them."""
    return ",".join(method.excitations)


def _mimo(method) -> str:
    """yes/no: a MIMO form for impulse responses; n/a for an estimator of ambient records only.

    An estimator of ambient records is given every output channel, whatever its MIMO flag.
    """
    if "impulse" not in method.excitations:
        return "n/a"
    return "yes" if method.mimo else "no"


@command
def methods(
    config: Annotated[Path | None, typer.Option(
        metavar="CONFIG", help="Also list the plugins of this study config.", show_default=False)] = None,
    fmt: Annotated[TextOrJson, typer.Option("--format", metavar="text|json", help="text or json.")] = "text",
) -> None:
    r"""List every estimator available: built-in, peers', entry points and a config's plugins.

    Each row names the estimator, its kind, the records it takes (impulse: free decays and
    impulse responses; ambient: output-only stationary records; both, comma-separated),
    whether it has a MIMO form for impulse responses, and where it comes from. Peers'
    estimators come with pip install 'mstd-bench\[peers]'; entry points are those of the group
    mstd_bench.estimators.
    """
    import tomllib

    from ..config import load_config
    from ..methods import catalogue, ignored_entry_points

    plugins, base = {}, None
    if config is not None:
        config = config_path(config)
        load_config(config)  # validates the whole config, plugins included
        doc = tomllib.loads(config.read_text(encoding="utf-8-sig"))
        plugins = doc.get("estimate", {}).get("plugins", {})
        base = config.resolve().parent
    rows = catalogue(plugins, base)
    for note in ignored_entry_points():
        warn(note)
    if fmt == "json":
        from ..jsonout import dumps

        typer.echo(dumps([{"name": name, "kind": kind, "status": status,
                           "records": list(method.excitations) if method else None,
                           "mimo": method.mimo if method else None,
                           "source": method.summary if method else None}
                          for method, name, kind, status in rows], indent=1))
        return
    width = max(len(name) for _, name, _, _ in rows)
    records = max(len("records"), *(len(_records(m)) for m, *_ in rows if m is not None))
    typer.echo(f"{'name':{width}}  {'kind':11}  {'records':{records}}  {'MIMO':4}  source")
    for method, name, kind, status in rows:
        if method is None:
            typer.echo(f"{name:{width}}  {kind:11}  {'-':{records}}  {'-':4}  unavailable: {status}")
        else:
            typer.echo(f"{name:{width}}  {method.kind:11}  {_records(method):{records}}  "
                       f"{_mimo(method):4}  {method.summary}")
