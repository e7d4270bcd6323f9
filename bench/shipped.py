"""The study configs shipped with the package (``configs/`` in the repository).

An installed package carries them as the package data ``bench.configs``; a source checkout or an
editable install finds them beside the package. Either way :func:`config_dir` is the one place
that knows where they are, so ``reproduce``, ``suite`` and ``perf`` work from any directory.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

from .errors import UserError


def config_dir() -> Path:
    """The directory of the shipped configs."""
    try:
        found = importlib.resources.files("bench.configs")
        if isinstance(found, Path) and (found / "fig1.toml").is_file():
            return found
    except ModuleNotFoundError:
        pass
    beside = Path(__file__).resolve().parents[1] / "configs"
    if (beside / "fig1.toml").is_file():
        return beside
    raise UserError("the shipped configs are missing from this installation of mstd-bench; "
                    "reinstall it")


def shipped(name: str) -> Path:
    """The shipped config ``name`` (``fig1``, ``suite/mimo``, ...), as a path.

    Raises
    ------
    UserError
        Naming the shipped configs when there is no such one.
    """
    path = config_dir() / f"{name.removesuffix('.toml')}.toml"
    if not path.is_file():
        raise UserError(f"no shipped config {name!r}; shipped: {', '.join(names())}")
    return path


def names() -> list[str]:
    """Every shipped config, as ``fig1``, ``suite/note``, ..."""
    root = config_dir()
    return sorted(str(p.relative_to(root).with_suffix("")) for p in root.rglob("*.toml"))


def summary(path: Path) -> str:
    """The first comment line of a shipped config (what it is)."""
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").strip()
    return ""
