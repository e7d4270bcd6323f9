"""Run directories: per-unit work files, tidy tables and the manifest, all written atomically.

Layout of a run directory::

    manifest.json      resolved config, study hash, seed, versions, git commit, times, status
    summary.csv        one row per (snr_db, columns, method, mode)
    differences.csv    one row per (snr_db, columns, mode, method): method - reference, with CIs
    trends.csv         slopes and averages of each difference across column counts, with CIs
    claims.csv         the Note's claims judged on the tables (``mstd-bench verify``)
    fig1.png/pdf       rendered from differences.csv by :mod:`bench.plotting`
    chunks/*.npz       per-realisation estimates of each finished work unit (resume; not committed)

Every file is written to a temporary name in the same directory and renamed into place, so an
interrupted run never leaves a half-written file. Work is keyed by the study hash
(:meth:`bench.config.Config.study_hash`, which includes the format version): work of another
study is never mixed in.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import shutil
import subprocess
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .config import FORMAT_VERSION, Config
from .sweep import UnitResult, WorkUnit

MANIFEST = "manifest.json"
SUMMARY = "summary.csv"
DIFFERENCES = "differences.csv"
TRENDS = "trends.csv"
CLAIMS = "claims.csv"
CHUNKS = "chunks"
_PACKAGES = ("mstd-bench", "numpy", "scipy", "pandas", "matplotlib", "joblib", "threadpoolctl",
             "typer")


class StoreError(RuntimeError):
    """A run directory cannot be used as asked. ``str()`` is the one-line user message."""


def utc_now() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat()


def atomic_write(path: Path, write) -> None:
    """Call ``write(tmp_path)`` then rename the temporary file onto ``path``."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))


def write_csv(path: Path, table: pd.DataFrame) -> None:
    """A tidy table as CSV, floats at full round-trip precision (pandas' default repr)."""
    atomic_write(path, lambda p: table.to_csv(p, index=False, lineterminator="\n"))


def versions() -> dict[str, str]:
    """Versions of Python and of the packages that produce the results."""
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def git_state() -> dict[str, Any]:
    """Commit and dirtiness of the checkout the run is made from (cwd), or nulls outside git.

    ``dirty`` means uncommitted changes to tracked files other than those under ``results/``:
    regenerating the committed results (the tool's own outputs) does not make the code dirty.
    """
    def git(*args: str) -> str | None:
        try:
            out = subprocess.run(["git", *args], capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.SubprocessError):
            return None
        return out.stdout.strip() if out.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    dirty = None
    if commit is not None:
        status = git("status", "--porcelain", "--untracked-files=no", "--", ".",
                     ":(top,exclude)results")
        dirty = bool(status) if status is not None else None
    return {"commit": commit, "dirty": dirty}


class RunStore:
    """A run directory for one study.

    Parameters
    ----------
    root : Path
        The directory (created by :meth:`open` if missing).
    config : Config
        The validated study whose work this directory holds.
    """

    def __init__(self, root: Path, config: Config):
        self.root = Path(root)
        self.config = config
        self.hash = config.study_hash()

    @property
    def chunk_dir(self) -> Path:
        return self.root / CHUNKS

    def existing_manifest(self) -> dict[str, Any] | None:
        """The manifest already in the directory, if any (unparseable counts as foreign)."""
        path = self.root / MANIFEST
        if not path.exists():
            return None
        try:
            return json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return {}

    def open(self, force: bool = False, command: str | None = None,
             replace_finished: bool = False) -> dict[str, Any]:
        """Prepare the directory for this study and record the manifest before any work.

        ``replace_finished`` starts afresh over a *finished* run of another study or version
        (there is nothing to resume: its tables are what this run regenerates), as
        ``mstd-bench reproduce`` does over the committed results.

        Raises
        ------
        StoreError
            When the directory holds results of another study or format version and ``force``
            is false.
        """
        if self.root.exists() and not self.root.is_dir():
            raise StoreError(f"--out {self.root} exists and is not a directory")
        old = self.existing_manifest()
        foreign = old is not None and (
            old.get("study_hash") != self.hash or old.get("format_version") != FORMAT_VERSION
        )
        if self.root.exists() and old is None and any(self.chunk_dir.glob("*.npz")):
            foreign = True
        if foreign and replace_finished and (old or {}).get("status") == "complete":
            force = True
        if foreign and not force:
            raise StoreError(
                f"{self.root} holds results of another study or format version "
                f"(hash {(old or {}).get('study_hash')!r}, this study {self.hash!r}); "
                "choose another --out or pass --force to start afresh"
            )
        self.root.mkdir(parents=True, exist_ok=True)
        if foreign or force:
            shutil.rmtree(self.chunk_dir, ignore_errors=True)
            for name in (SUMMARY, DIFFERENCES, TRENDS, CLAIMS):
                (self.root / name).unlink(missing_ok=True)
        self.chunk_dir.mkdir(exist_ok=True)
        for stale in self.chunk_dir.glob(".*.tmp"):  # left by a killed run; never complete
            stale.unlink(missing_ok=True)
        resumable = sum(1 for _ in self.chunk_dir.glob("*.npz"))
        manifest = {
            "format_version": FORMAT_VERSION,
            "study_hash": self.hash,
            "name": self.config.name,
            "seed": self.config.sweep.seed,
            "config": self.config.to_dict(),
            "versions": versions(),
            "git": git_state(),
            "command": command,
            "first_started_utc": (old or {}).get("first_started_utc") if resumable else None,
            "started_utc": utc_now(),
            "finished_utc": None,
            "status": "running",
        }
        manifest["first_started_utc"] = manifest["first_started_utc"] or manifest["started_utc"]
        self.write_manifest(manifest)
        return manifest

    def write_manifest(self, manifest: dict[str, Any]) -> None:
        atomic_text(self.root / MANIFEST, json.dumps(manifest, indent=2, sort_keys=False) + "\n")

    def _chunk_path(self, unit: WorkUnit) -> Path:
        return self.chunk_dir / f"{unit.key}.npz"

    def save_unit(self, res: UnitResult) -> None:
        """Store one finished unit atomically."""
        def write(p: Path) -> None:
            with open(p, "wb") as fh:
                np.savez(fh, damping=res.damping, frequency_hz=res.frequency_hz,
                         study_hash=np.array(self.hash))
        atomic_write(self._chunk_path(res.unit), write)

    def load_unit(self, unit: WorkUnit) -> UnitResult | None:
        """A stored unit of this study, or ``None`` when absent, unreadable or foreign."""
        path = self._chunk_path(unit)
        if not path.exists():
            return None
        try:
            with np.load(path) as z:
                if str(z["study_hash"]) != self.hash:
                    return None
                return UnitResult(unit, z["damping"].copy(), z["frequency_hz"].copy())
        except (OSError, ValueError, KeyError, EOFError):
            return None

    def write_tables(self, tables: dict[str, pd.DataFrame]) -> None:
        """Write each table (file name -> frame) atomically."""
        for name, table in tables.items():
            write_csv(self.root / name, table)
