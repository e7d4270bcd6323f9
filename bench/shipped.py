"""The study configs shipped with the package (``configs/`` in the repository).

An installed package carries them as the package data ``bench.configs``; a source checkout or an
editable install finds them beside the package. Either way :func:`config_dir` is the one place
that knows where they are, so ``reproduce``, ``suite`` and ``perf`` work from any directory.
"""

from __future__ import annotations

from pathlib import Path

from .errors import UserError


def config_dir() -> Path:
    """The directory of the shipped configs."""
    # An installed package has them at bench/configs/ (a namespace package, whose
    # importlib.resources handle is not a plain Path); a checkout has them beside bench/.
    here = Path(__file__).resolve().parent
    for candidate in (here / "configs", here.parent / "configs"):
        if (candidate / "fig1.toml").is_file():
            return candidate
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
