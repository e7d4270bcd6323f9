"""Run directories: the one owner of their layout, for writing and reading.

:class:`RunStore` writes them, :func:`read_run` reads them.

Layout of a run directory::

    manifest.json        the results' record: resolved config (without ``[run]``), study hash,
                         format and kernel versions, seed, estimators' identities, status, and
                         ``outputs``: every file the tool wrote here (with row counts); nothing
                         in it depends on the machine, the time or the execution settings, so
                         the same results give the same bytes
    provenance.json      how they were last computed: command, package versions, git commit,
                         times, ``[run]`` settings, worker count, backend, units resumed
    summary.csv          one row per (snr_db, columns, method, mode)
    differences.csv      one row per (snr_db, columns, method, mode): method - reference, with CIs
    trends.csv           per (snr_db, method, mode): slopes and averages of each difference
                         across column counts, with CIs
    claims.csv           the Note's claims judged on the tables (``mstd-bench verify``)
    timing.csv           seconds each estimator computation took (a measurement)
    *.png, *.pdf         figures rendered from the tables by :mod:`bench.plotting`
    chunks/*.npz         per-realisation estimates of each finished work unit (resume)
    .mstd-bench.lock     held (``flock``) by the one process writing the directory

The directory is the user's. The tool refuses a non-empty directory that holds no manifest of
its own, and it replaces only files its manifest lists as its own: every name is recorded in the
manifest before the file is written, and a file of one of the tool's names that the manifest
does not list is the user's, so a command that would write it is refused (one message, nothing
changed). ``--force`` removes only what the manifest lists (and work-unit files in ``chunks/``).
What a killed process leaves half-written is a temporary file of a name only this tool makes
(:func:`bench.files.temporary_target`) and is removed by the next command that writes the
directory. One process writes a directory at a time. Every file is written atomically
(:func:`bench.files.atomic_write`), and the manifest's ``status`` is ``running`` while a run
works, then ``complete``, ``interrupted`` or ``failed``. Work is keyed by the study hash
(:meth:`bench.config.Config.study_hash`, which includes the format and kernel versions): work of
another study is never mixed in, and a damaged work file is recomputed.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import io
import json
import os
import platform
import re
import socket
import subprocess
import zipfile
import zlib
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import config as _config
from .config import FORMAT_VERSION, Config
from .errors import UserError
from .files import (
    TMP_SUFFIX,
    ReadError,
    atomic_text,
    atomic_write,
    claim_directory,
    read_bounded,
    temporary_target,
)
from .work import UnitResult, WorkUnit

if TYPE_CHECKING:  # pandas is imported where a table is read or written, not by every command
    import pandas as pd

MANIFEST = "manifest.json"
PROVENANCE = "provenance.json"
SUMMARY = "summary.csv"
DIFFERENCES = "differences.csv"
TRENDS = "trends.csv"
CLAIMS = "claims.csv"
TIMING = "timing.csv"
TABLES = (SUMMARY, DIFFERENCES, TRENDS, CLAIMS, TIMING)
CHUNKS = "chunks"
LOCK = ".mstd-bench.lock"
#: What a manifest written before ``outputs`` were recorded implies the tool wrote.
_LEGACY_OUTPUTS = (SUMMARY, DIFFERENCES, TRENDS, CLAIMS, "fig1.png", "fig1.pdf", "efficiency.png",
                   "efficiency.pdf")
_MANIFEST_LIMIT = 64 * 2**20
_CHUNK_LIMIT = 2 * 2**30
_TABLE_LIMIT = 4 * 2**30
#: Columns of the tables that hold text; every other column is numeric.
TEXT_COLUMNS = frozenset({"method", "reference", "quantity", "statistic", "claim", "part",
                          "verdict", "rule", "reason", "text", "computation", "methods"})
#: The key of a grid row, in the order of every table's key columns and rows (a swept study's
#: key columns come first, besides these): SNR, column count, method, mode.
GRID_KEY = ("snr_db", "columns", "method", "mode")
#: The key of a ``differences.csv`` row (method minus ``reference``).
DIFFERENCES_KEY = (*GRID_KEY, "reference")
#: The key of a ``trends.csv`` row: a combination across column counts has no ``columns``.
TRENDS_KEY = ("snr_db", "method", "mode", "reference", "quantity", "statistic")
#: The key of each table's rows.
KEY_COLUMNS = {SUMMARY: GRID_KEY, DIFFERENCES: DIFFERENCES_KEY, TRENDS: TRENDS_KEY,
               TIMING: ("computation",)}
#: Columns a table must have to be read (its key and what every reader uses).
REQUIRED_COLUMNS = {
    SUMMARY: (*GRID_KEY, "realisations", "failures"),
    DIFFERENCES: (*DIFFERENCES_KEY, "paired"),
    TRENDS: (*TRENDS_KEY, "estimate", "se", "ci_low", "ci_high"),
    CLAIMS: ("claim", "part", "verdict"),
    TIMING: ("computation", "records", "seconds"),
}
#: A work file of this tool in ``chunks/``: finished (``KEY.npz``) or being written
#: (``.KEY.npz.*.mstd-bench-tmp``, see :func:`bench.files.atomic_write`; ``.KEY.npz.*.tmp``
#: from earlier versions).
_CHUNK_FILE = re.compile(rf"(?P<tmp>\.)?{WorkUnit.KEY_PATTERN}\.npz"
                         rf"(?(tmp)\.[^/]+(?:\.tmp|{re.escape(TMP_SUFFIX)}))")
_PACKAGES = ("mstd-bench", "numpy", "scipy", "pandas", "matplotlib", "joblib", "threadpoolctl",
             "typer")


class StoreError(UserError):
    """A run directory cannot be used as asked. ``str()`` is the one-line user message."""


def utc_now() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat()


def write_csv(path: Path, table: pd.DataFrame) -> None:
    """A tidy table as CSV, floats at full round-trip precision (pandas' default repr)."""
    atomic_write(path, lambda p: table.to_csv(p, index=False, lineterminator="\n"))


def nullable_integers(table: pd.DataFrame, columns) -> pd.DataFrame:
    """``table`` with each of ``columns`` it has as pandas' nullable ``Int64``.

    A count column that is empty in some rows is float64 in pandas, and would be written
    ``200.0``; as ``Int64`` it is written ``200``, and an empty cell where there is no value.

    Raises
    ------
    TypeError
        When one of the columns holds a value that is not a whole number.
    """
    out = table.copy()
    for col in columns:
        if col in out:
            out[col] = out[col].astype("Int64")
    return out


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


# --------------------------------------------------------------------------- the lock


def _holder_text(path: Path) -> str:
    """Who holds a lock file, from what it wrote into it."""
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
        return (f"pid {info['pid']} on {info['host']}, since {info['since']}: "
                f"{info.get('command') or 'mstd-bench'}")
    except (OSError, ValueError, KeyError, TypeError):
        return "another mstd-bench process"


def lock_holder(root: Path) -> str | None:
    """Who holds ``root``'s lock, or ``None`` when no process does (nothing is created)."""
    import fcntl

    path = Path(root) / LOCK
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:
        return _holder_text(path)
    finally:
        os.close(fd)
    return None


def _in_use(root: Path, holder: str) -> StoreError:
    return StoreError(f"{root} is in use by {holder}; wait for it to finish or choose another "
                      "--out")


class RunLock:
    """An exclusive ``flock`` on ``root/.mstd-bench.lock``, released on :meth:`release` or exit.

    The kernel drops the lock when the holding process dies, however it dies, so a killed run
    never leaves its directory locked.
    """

    def __init__(self, root: Path, command: str | None):
        import fcntl

        self.path = Path(root) / LOCK
        try:
            # never through a symbolic link: the lock file is ours, whatever else lies there
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o666)
        except OSError as exc:
            what = ("is a symbolic link, not this tool's lock file" if exc.errno == errno.ELOOP
                    else f"cannot be created ({exc.strerror})")
            raise StoreError(f"{self.path} {what}: {root} cannot be written") from None
        fh = os.fdopen(fd, "r+", encoding="utf-8")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            fh.close()
            if exc.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise
            raise _in_use(root, _holder_text(self.path)) from None
        fh.seek(0)
        fh.truncate()
        fh.write(json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                             "since": utc_now(), "command": command}))
        fh.flush()
        self._fh = fh

    def release(self) -> None:
        """Give the lock up (idempotent)."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None


# --------------------------------------------------------------------------- reading


def _manifest_of(root: Path) -> dict[str, Any] | None:
    """The manifest in ``root``, ``None`` if there is none; :class:`StoreError` if damaged."""
    path = root / MANIFEST
    if not path.exists() and not path.is_symlink():
        return None
    try:
        text = read_bounded(path, _MANIFEST_LIMIT).decode("utf-8")
        doc = json.loads(text)
    except ReadError as exc:
        raise StoreError(f"{path} {exc.reason}: the run directory is damaged") from None
    except (UnicodeDecodeError, ValueError) as exc:
        raise StoreError(f"{path} is not valid JSON ({exc.__class__.__name__}): the run "
                         "directory is damaged") from None
    if not isinstance(doc, dict):
        raise StoreError(f"{path} holds a JSON {_json_type(doc)}, not an object: the run "
                         "directory is damaged")
    for where, kind in _MANIFEST_SCHEMA + _MANIFEST_OPTIONAL:
        value, ok = _lookup(doc, where)
        if not ok and (where, kind) in _MANIFEST_OPTIONAL:
            continue
        if not ok or not _is(value, kind):
            shown = "missing" if not ok else f"a JSON {_json_type(value)}"
            raise StoreError(f"{path}: {where} is {shown}, expected a JSON {kind}: the run "
                             "directory is damaged")
    outputs = doc.get("outputs")
    if outputs is not None and not (isinstance(outputs, dict) and all(
            isinstance(v, dict) and _is(v.get("rows", 0), "integer") for v in outputs.values())):
        raise StoreError(f"{path}: outputs is not an object of file name -> {{rows}}: the run "
                         "directory is damaged")
    return doc


#: What a manifest must hold for the readers (dotted path, JSON type).
_MANIFEST_SCHEMA = (
    ("format_version", "integer"), ("study_hash", "string"), ("status", "string"),
    ("seed", "integer"), ("config", "object"), ("config.name", "string"),
    ("config.signal", "object"), ("config.signal.samples", "integer"),
    ("config.signal.frequency_unit", "string"), ("config.sweep", "object"),
    ("config.sweep.snr_db", "array"), ("config.sweep.realisations", "integer"),
    ("config.estimate", "object"), ("config.estimate.methods", "array"),
    ("config.estimate.reference", "string"), ("config.estimate.order", "integer"),
)
#: What a manifest may hold, of this type where it does (the swept fields decide the readers'
#: key columns and which claims apply).
_MANIFEST_OPTIONAL = (("config.sweep.axes", "object"), ("config.noise", "object"))
_JSON_TYPES = {"object": dict, "array": list, "string": str, "number": (int, float),
               "integer": int, "boolean": bool}


def _is(value, kind: str) -> bool:
    if isinstance(value, bool) and kind != "boolean":
        return False  # JSON true is not the number 1
    return isinstance(value, _JSON_TYPES[kind])


def _json_type(value) -> str:
    for name, kind in (("null", type(None)), ("boolean", bool), ("string", str),
                       ("array", list), ("object", dict), ("number", (int, float))):
        if isinstance(value, kind):
            return name
    return type(value).__name__


def _lookup(doc: dict, where: str):
    value = doc
    for key in where.split("."):
        if not isinstance(value, dict) or key not in value:
            return None, False
        value = value[key]
    return value, True


def _provenance_of(root: Path) -> dict[str, Any]:
    """``root``'s provenance record, or an empty one where it is missing or unreadable.

    It is informative only (how the results were last computed): no reader depends on it.
    """
    try:
        doc = json.loads(read_bounded(root / PROVENANCE, _MANIFEST_LIMIT).decode("utf-8"))
    except (ReadError, UnicodeDecodeError, ValueError):
        return {}
    return doc if isinstance(doc, dict) else {}


def _unfinished(root: Path, manifest: dict[str, Any]) -> str:
    """Why a run directory whose manifest does not say ``complete`` cannot be read."""
    status = manifest.get("status")
    # the command is in the provenance record; a manifest of an earlier version held it
    command = (_provenance_of(root).get("command") or manifest.get("command")
               or "the same mstd-bench run command")
    if status == "running":
        holder = lock_holder(root)
        if holder is not None:
            return f"{root} is still being written by {holder}"
        return (f"{root} holds an unfinished run (status 'running', but no process is writing "
                f"it: it was killed); re-run `{command}` to finish it")
    if status in ("interrupted", "failed"):
        why = f": {manifest['error']}" if manifest.get("error") else ""
        return (f"{root} holds an unfinished run (status {status!r}{why}); re-run `{command}` "
                "to finish it")
    return f"{root}/{MANIFEST}: status = {status!r} is not one this tool writes"


#: Columns that hold counts: non-negative integers.
_COUNT_COLUMNS = ("columns", "mode", "realisations", "failures", "misidentified", "paired",
                  "records", "bound_informative")


def _parse_table(path: Path, name: str, axes: tuple[str, ...] = ()) -> pd.DataFrame:
    import pandas as pd

    try:
        raw = read_bounded(path, _TABLE_LIMIT)
    except ReadError as exc:
        raise StoreError(f"{path} {exc.reason}") from None
    try:
        frame = pd.read_csv(io.BytesIO(raw), dtype={c: str for c in TEXT_COLUMNS})
    except pd.errors.EmptyDataError:
        raise StoreError(f"{path} is empty (no header): the run directory is damaged") from None
    except (pd.errors.ParserError, UnicodeDecodeError, ValueError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__
        raise StoreError(f"{path} is not a readable CSV table ({first})") from None
    missing = [c for c in REQUIRED_COLUMNS.get(name, ()) if c not in frame]
    if missing:
        raise StoreError(f"{path} lacks the column(s) {', '.join(missing)}")
    for col in frame.columns:
        if col in TEXT_COLUMNS or pd.api.types.is_numeric_dtype(frame[col]):
            continue
        values = pd.to_numeric(frame[col], errors="coerce")
        bad = np.flatnonzero(values.isna() & frame[col].notna())
        if bad.size:
            i = int(bad[0])
            raise StoreError(f"{path}: row {i + 2}, column {col!r}: {frame[col].iloc[i]!r} is "
                             "not a number")
        frame[col] = values
    keys = [*(axes if name in (SUMMARY, DIFFERENCES, TRENDS) else ()), *KEY_COLUMNS.get(name, ())]
    keys = [k for k in keys if k in frame]
    for col in keys:
        empty = np.flatnonzero(frame[col].isna().to_numpy())
        if empty.size:
            raise StoreError(f"{path}: row {int(empty[0]) + 2}, column {col!r} is empty")
    for col in _COUNT_COLUMNS:
        if col not in frame:
            continue
        v = frame[col].to_numpy(float)
        bad = np.flatnonzero(np.isfinite(v) & ((v != np.round(v)) | (v < 0) | (v >= 2.0**53)))
        if bad.size:
            raise StoreError(f"{path}: row {int(bad[0]) + 2}, column {col!r}: "
                             f"{float(v[int(bad[0])])!r} is not a count (an integer >= 0)")
    dup = np.flatnonzero(frame.duplicated(keys).to_numpy()) if keys else []
    if len(dup):
        i = int(dup[0])
        raise StoreError(f"{path}: row {i + 2} repeats the key ("
                         + ", ".join(f"{k}={frame[k].iloc[i]}" for k in keys) + ") of an "
                         "earlier row")
    return frame


@dataclass
class RunDirectory:
    """A finished run directory, as read by :func:`read_run`.

    Attributes
    ----------
    root : Path
    manifest : dict
        The validated manifest (``config`` is the resolved config as plain data).
    """

    root: Path
    manifest: dict[str, Any]
    _tables: dict[str, pd.DataFrame] = field(default_factory=dict, repr=False)

    @property
    def config(self) -> dict[str, Any]:
        """The resolved config as recorded (plain data)."""
        return self.manifest["config"]

    def title(self) -> str:
        """A figure title: study, realisations, seed, frequency reading."""
        try:
            cfg = self.config
            return (f"{cfg['name']}: {cfg['sweep']['realisations']} realisations, seed "
                    f"{self.manifest['seed']}, frequencies read as "
                    f"{cfg['signal']['frequency_unit']}")
        except (KeyError, TypeError):
            return self.root.name

    def key_columns(self) -> list[str]:
        """A swept study's key columns besides (snr_db, columns, method, mode).

        They are its swept fields, and ``column_fraction`` where column counts were given as
        fractions.
        """
        sweep = self.config["sweep"]
        axes = list(sweep.get("axes") or {})
        fractions = isinstance(sweep.get("columns"), dict) and "fractions" in sweep["columns"]
        return axes + (["column_fraction"] if fractions else [])

    def has(self, name: str) -> bool:
        """Whether the run wrote table ``name``."""
        outputs = self.manifest.get("outputs")
        if isinstance(outputs, dict):
            return name in outputs
        return (self.root / name).exists()

    def table(self, name: str, columns: tuple[str, ...] = ()) -> pd.DataFrame:
        """Table ``name`` (e.g. ``SUMMARY``), checked; :class:`StoreError` when damaged.

        The checks: a readable regular file with a header, the table's required columns and
        the reader's own ``columns``, numbers in every numeric column, and as many rows as the
        manifest records (a truncated or header-only table is refused).
        """
        if name in self._tables:
            frame = self._tables[name]
            missing = [c for c in columns if c not in frame]
            if missing:
                raise StoreError(f"{self.root / name} lacks the column(s) {', '.join(missing)}")
            return frame
        path = self.root / name
        if not self.has(name) or not (path.exists() or path.is_symlink()):
            raise StoreError(f"{path} not found: {self.root} is not a finished run of this "
                             "tool, or the table was removed")
        frame = _parse_table(path, name, tuple(self.key_columns()))
        outputs = self.manifest.get("outputs")
        rows = outputs.get(name, {}).get("rows") if isinstance(outputs, dict) else None
        if isinstance(rows, int) and len(frame) != rows:
            raise StoreError(f"{path} has {len(frame)} rows where the manifest records {rows}: "
                             "it was truncated or edited; re-run to regenerate it")
        if not len(frame) and name in (SUMMARY,):
            raise StoreError(f"{path} has a header but no rows: the run directory is damaged")
        self._tables[name] = frame
        return self.table(name, columns)


def holds_complete(root: str | Path, study_hash: str) -> bool:
    """Whether ``root`` holds a complete run of the study of ``study_hash`` (nothing raised)."""
    try:
        manifest = _manifest_of(Path(root))
    except (StoreError, OSError):
        return False
    return (manifest is not None and manifest["status"] == "complete"
            and manifest["study_hash"] == study_hash)


def read_run(root: str | Path) -> RunDirectory:
    """Open a finished run directory for reading; nothing in it is changed.

    Raises
    ------
    StoreError
        When ``root`` is not a directory, holds no manifest or a damaged one, holds another
        format version, or holds a run that is not complete (still running, interrupted,
        killed or failed), each with a message that says which and what to do.
    """
    root = Path(root)
    if not root.is_dir():
        what = "does not exist" if not root.exists() else "is not a directory"
        raise StoreError(f"{root} {what}: expected a run directory")
    manifest = _manifest_of(root)
    if manifest is None:
        raise StoreError(f"{root} holds no {MANIFEST}: it is not a run directory of this tool")
    if manifest["format_version"] != FORMAT_VERSION:
        raise StoreError(f"{root} was written in format version {manifest['format_version']}; "
                         f"this version of mstd-bench reads {FORMAT_VERSION}: re-run its study")
    if manifest["status"] != "complete":
        raise StoreError(_unfinished(root, manifest))
    return RunDirectory(root, manifest)


# --------------------------------------------------------------------------- writing


def _regular_or_absent(path: Path, what: str) -> None:
    if (path.exists() or path.is_symlink()) and not path.is_file():
        kind = "is a directory" if path.is_dir() else "is not a regular file"
        raise StoreError(f"{path} {kind}: {what} cannot be written there")


def _listed(manifest: dict[str, Any] | None) -> set[str]:
    """The names a manifest of this tool lists as written by the tool."""
    if manifest is None:
        return set()
    outputs = manifest.get("outputs")
    return set(outputs) if isinstance(outputs, dict) else set(_LEGACY_OUTPUTS)


def refuse_users_files(root: Path, manifest: dict[str, Any] | None, names) -> None:
    """Refuse to write ``names`` into ``root`` where one is a file the manifest does not list.

    Such a file is the user's (the tool records every name in the manifest before it writes the
    file), so it is never replaced.

    Raises
    ------
    StoreError
        Naming the files, before anything is written.
    """
    listed = _listed(manifest)
    theirs = [str(root / n) for n in dict.fromkeys(names)
              if n not in listed and ((root / n).exists() or (root / n).is_symlink())]
    if theirs:
        shown = ", ".join(theirs[:3]) + (", ..." if len(theirs) > 3 else "")
        one = len(theirs) == 1
        raise StoreError(
            f"{shown} {'is not a file' if one else 'are not files'} this tool wrote ({MANIFEST} "
            f"does not list {'it' if one else 'them'}) and the tool never replaces a file of "
            f"yours: move {'it' if one else 'them'} away or choose another directory (nothing "
            "was changed)")


def remove_temporaries(root: Path, names) -> list[str]:
    """Remove the temporary files a killed process left for ``names`` in ``root``.

    Only this tool's temporary names (see :func:`bench.files.temporary_target`) of files it
    owns, and only regular files; returns the names removed.
    """
    names, removed = set(names), []
    try:
        entries = list(root.iterdir())
    except OSError:
        return removed
    for p in entries:
        if temporary_target(p.name) in names and p.is_file() and not p.is_symlink():
            p.unlink(missing_ok=True)
            removed.append(p.name)
    return removed


_ABSENT = object()


def _differ(a: Any, b: Any, path: str, out: list[tuple[str, Any, Any]]) -> None:
    """Append ``(dotted path, a's, b's)`` for each place where two JSON-like values differ.

    Tables are compared key by key, lists of tables item by item numbered from 1, as a config
    names them (``signal.modes.2.frequency``); anything else as a whole.
    """
    def tables(v):
        return isinstance(v, list) and v and all(isinstance(x, dict) for x in v)

    if isinstance(a, dict) and isinstance(b, dict):
        for key in dict.fromkeys([*b, *a]):  # in the order of the study as it is now
            _differ(a.get(key, _ABSENT), b.get(key, _ABSENT), f"{path}.{key}" if path else key,
                    out)
    elif tables(a) and tables(b):
        for i in range(max(len(a), len(b))):
            _differ(a[i] if i < len(a) else _ABSENT, b[i] if i < len(b) else _ABSENT,
                    f"{path}.{i + 1}", out)
    elif a != b or isinstance(a, bool) != isinstance(b, bool):  # JSON true is not 1
        out.append((path, a, b))


def _shown_value(value: Any, width: int = 60) -> str:
    if value is _ABSENT:
        return "absent"
    text = json.dumps(value)
    if len(text) <= width:
        return text
    if isinstance(value, str):  # a digest or a path: its start, inside its quotes
        return json.dumps(value[: width - 12])[:-1] + '..."'
    return text[: width - 4] + " ..."


def _study_record(manifest: dict[str, Any]) -> dict[str, Any]:
    """What determines a run's results, as its manifest records them (the study hash's inputs)."""
    config = {k: v for k, v in (manifest.get("config") or {}).items() if k != "run"}
    estimators = {e.get("name"): {k: v for k, v in e.items() if k != "name"}
                  for e in manifest.get("estimators") or () if isinstance(e, dict)}
    return {"format_version": manifest.get("format_version"),
            "kernel_version": manifest.get("kernel_version", _ABSENT), **config,
            "estimators": estimators}


def study_differences(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """What differs between the studies of two manifests: ``FIELD: OLD in the run, NEW now``.

    Fields are named as in a config (``sweep.realisations``, ``signal.modes.2.damping``), the
    estimators' identities as ``estimators.NAME.FIELD``; ``[run]`` never changes a result and is
    not compared.
    """
    ra, rb = _study_record(old), _study_record(new)
    for r, other in ((ra, rb), (rb, ra)):  # an estimator on one side only: estimate.methods says so
        r["estimators"] = {k: v for k, v in r["estimators"].items() if k in other["estimators"]}
    if ra["kernel_version"] is _ABSENT:
        # an earlier version did not record it: it differs only if nothing else does
        ra["kernel_version"] = rb["kernel_version"]
    found: list[tuple[str, Any, Any]] = []
    _differ(ra, rb, "", found)
    return [f"{key}: {_shown_value(x)} in the run, {_shown_value(y)} now" for key, x, y in found]


def _write_manifest(root: Path, manifest: dict[str, Any]) -> None:
    """Write ``manifest`` into ``root`` atomically; the same record gives the same bytes.

    The outputs are listed by name, whatever the order the files were written in.
    """
    if isinstance(manifest.get("outputs"), dict):
        manifest["outputs"] = dict(sorted(manifest["outputs"].items()))
    atomic_text(root / MANIFEST, json.dumps(manifest, indent=2) + "\n")


class RunStore:
    """Writes one study's run directory.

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
        self.manifest: dict[str, Any] = {}
        self.provenance: dict[str, Any] = {}
        self.damaged: list[str] = []
        self._outputs: tuple[str, ...] = ()
        self._lock: RunLock | None = None

    @property
    def chunk_dir(self) -> Path:
        """The directory of the work units' files."""
        return self.root / CHUNKS

    # ---------------------------------------------------------------- opening

    def _check_paths(self, outputs: tuple[str, ...]) -> dict[str, Any] | None:
        """Every check of the paths that can be made without writing; the existing manifest."""
        root = self.root
        if not claim_directory(root, error=StoreError):
            return None
        old = _manifest_of(root)
        if old is None:
            # what a run killed before its manifest was written can leave: the lock, and an
            # empty chunks/ of an older version of this tool
            others = sorted(p.name for p in root.iterdir() if p.name != LOCK and not (
                p.name == CHUNKS and p.is_dir() and not p.is_symlink() and not any(p.iterdir())))
            if others:
                shown = ", ".join(others[:3]) + (", ..." if len(others) > 3 else "")
                raise StoreError(
                    f"--out {root} is not empty ({shown}) and holds no {MANIFEST} of this tool: "
                    "choose a new or empty directory (the tool never writes into one it did "
                    "not make a run directory)")
        for name in (MANIFEST, *outputs):
            _regular_or_absent(root / name, name)
        if (self.chunk_dir.exists() or self.chunk_dir.is_symlink()) \
                and not self.chunk_dir.is_dir():
            raise StoreError(f"{self.chunk_dir} is not a directory: work files cannot be "
                             "stored there")
        return old

    def _replaces(self, old: dict[str, Any], force: bool, replace_finished: bool) -> bool:
        """Whether the run replaces ``old`` (another study's, or ``force``); refuses if it may not."""
        foreign = (old["study_hash"] != self.hash or old["format_version"] != FORMAT_VERSION)
        if foreign and replace_finished and old.get("status") == "complete":
            force = True
        if foreign and not force:
            found = study_differences(old, self._record())
            what = "; ".join(found[:3]) + (f"; and {len(found) - 3} more" if len(found) > 3
                                           else "")
            if not found:  # the kernels changed, as recorded by the hash alone
                what = (f"the estimators' kernels or the storage format changed (study hash "
                        f"{old['study_hash']!r} in the run, {self.hash!r} now)")
            raise StoreError(f"{self.root} holds results of another study ({what}); choose "
                             "another --out or pass --force to replace them")
        return foreign or force

    def check(self, force: bool = False, replace_finished: bool = False,
              outputs: tuple[str, ...] = TABLES) -> dict[str, Any] | None:
        """Every refusal :meth:`open` can make, without writing anything; the existing manifest.

        Raises
        ------
        StoreError
            When the directory cannot be made, is another process's, is not empty and holds no
            manifest, holds a damaged manifest, holds results of another study or format
            version and neither ``force`` nor ``replace_finished`` allows replacing them, or
            holds a file of the user's under one of ``outputs``.
        """
        old = self._check_paths(outputs)
        holder = lock_holder(self.root)
        if holder is not None:
            raise _in_use(self.root, holder)
        return self._check_study(old, force, replace_finished, outputs)

    def _check_study(self, old: dict[str, Any] | None, force: bool, replace_finished: bool,
                     outputs: tuple[str, ...]) -> dict[str, Any] | None:
        if old is not None:
            self._replaces(old, force, replace_finished)
            refuse_users_files(self.root, old, (*outputs, PROVENANCE))
        return old

    def _record(self) -> dict[str, Any]:
        """The manifest's record of this study (what :func:`study_differences` compares)."""
        # the kernel version the study hash is made with
        config = self.config.to_dict()
        del config["run"]  # execution settings, which never change a result: see provenance
        return {"format_version": FORMAT_VERSION, "kernel_version": _config.KERNEL_VERSION,
                "config": config,
                "estimators": [self.config.estimate.method(m).identity()
                               for m in self.config.estimate.methods]}

    def open(self, force: bool = False, command: str | None = None,
             replace_finished: bool = False, outputs: tuple[str, ...] = TABLES) -> dict[str, Any]:
        """Lock the directory for this study and record the manifest before any work.

        ``outputs`` are the names the run will write: each must be a regular file or absent, and
        one that exists must be listed by the existing manifest (else it is the user's).

        ``replace_finished`` starts afresh over a *finished* run of another study or version
        (there is nothing to resume: its tables are what this run regenerates), as
        ``mstd-bench reproduce`` does over the committed results.

        Raises
        ------
        StoreError
            Before anything is written, in every case of :meth:`check`.
        """
        self._check_paths(outputs)
        self.root.mkdir(parents=True, exist_ok=True)
        self._lock = RunLock(self.root, command)
        try:
            # now that no other process can change it
            old = self._check_study(self._check_paths(outputs), force, replace_finished, outputs)
            if old is not None and self._replaces(old, force, replace_finished):
                self._remove_outputs(old)
                old = None
            resumable = self.chunk_dir.is_dir() and any(
                _CHUNK_FILE.fullmatch(p.name) for p in self.chunk_dir.iterdir()
                if not p.name.startswith("."))
            earlier = {**(old or {}), **_provenance_of(self.root)} if resumable else {}
            started = utc_now()
            provenance = {
                "command": command,
                "versions": versions(),
                "git": git_state(),
                "first_started_utc": earlier.get("first_started_utc") or started,
                "started_utc": started,
                "finished_utc": None,
                "run": self.config.to_dict()["run"],
            }
            listed = (old or {}).get("outputs")
            record = self._record()
            self._outputs = tuple(outputs)
            self.manifest = {
                "format_version": record["format_version"],
                "kernel_version": record["kernel_version"],
                "study_hash": self.hash,
                "name": self.config.name,
                "seed": self.config.sweep.seed,
                "config": record["config"],
                "estimators": record["estimators"],
                "status": "running",
                # the provenance record is listed before it is written
                "outputs": {**(listed if isinstance(listed, dict) else {}), PROVENANCE: {}},
            }
            self.provenance = provenance
            # the manifest first: a directory the tool has written into always says so
            self.write_manifest()
            self._write_provenance()
            remove_temporaries(self.root, self._owned())
            self.chunk_dir.mkdir(exist_ok=True)
            for p in self.chunk_dir.iterdir():  # left by a killed run: never complete
                if p.name.startswith(".") and _CHUNK_FILE.fullmatch(p.name) and p.is_file():
                    p.unlink(missing_ok=True)
        except BaseException as exc:
            self.abandon(exc)  # once the manifest says running, an interrupt is recorded too
            self.release()
            raise
        return self.manifest

    def _owned(self) -> set[str]:
        """The names this run may write: the manifest, its outputs and what the manifest lists."""
        return {MANIFEST, PROVENANCE, *self._outputs, *_listed(self.manifest)}

    def _remove_outputs(self, old: dict[str, Any]) -> None:
        """Remove what ``old`` (a manifest of this tool) says the tool wrote, and work files."""
        names = sorted(_listed(old))
        for name in names + [MANIFEST]:
            path = self.root / str(name)
            # only plain names in this directory, and only regular files
            if (isinstance(name, str) and name == Path(name).name and not name.startswith(".")
                    and path.is_file() and not path.is_symlink()):
                path.unlink()
        remove_temporaries(self.root, {MANIFEST, *names})
        if self.chunk_dir.is_dir():
            for p in self.chunk_dir.iterdir():
                if _CHUNK_FILE.fullmatch(p.name) and p.is_file() and not p.is_symlink():
                    p.unlink()
            with contextlib.suppress(OSError):
                self.chunk_dir.rmdir()  # only if nothing else is left in it

    def release(self) -> None:
        """Give up the directory's lock (idempotent)."""
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    # ---------------------------------------------------------------- writing

    def write_manifest(self) -> None:
        """Write the manifest as it stands (atomically)."""
        _write_manifest(self.root, self.manifest)

    def _write_provenance(self) -> None:
        atomic_text(self.root / PROVENANCE, json.dumps(self.provenance, indent=2) + "\n")

    def record(self, name: str, rows: int | None = None) -> None:
        """Note in the manifest (written later) that the tool writes ``name``."""
        self.manifest.setdefault("outputs", {})[name] = {} if rows is None else {"rows": rows}

    def claim(self, names: dict[str, int | None]) -> None:
        """Record ``names`` (``name -> rows``) in the manifest, and write it, before writing them.

        Raises
        ------
        StoreError
            When one of them is a file of the user's (not listed by the manifest).
        """
        refuse_users_files(self.root, self.manifest, names)
        for name, rows in names.items():
            self.record(name, rows)
        self.write_manifest()

    def finish(self, status: str, provenance: dict[str, Any] | None = None,
               **fields: Any) -> None:
        """Record the run's end (``complete``, ``interrupted`` or ``failed``) and unlock.

        ``fields`` go into the manifest, ``provenance`` into the provenance record. Only the
        first call counts: an interrupt arriving after a run completed does not make it
        ``interrupted``.
        """
        if self.manifest.get("status") != "running":
            return
        self.manifest.update(status=status, **fields)
        self.provenance.update(finished_utc=utc_now(), **(provenance or {}))
        try:
            remove_temporaries(self.root, self._owned())
            self._write_provenance()
            self.write_manifest()
        finally:
            self.release()

    def abandon(self, exc: BaseException) -> None:
        """Record a run ended by ``exc``: ``interrupted`` for an interrupt, else ``failed``."""
        if isinstance(exc, KeyboardInterrupt):
            self.finish("interrupted", error=str(exc) or "interrupted (Ctrl-C)")
        else:
            self.finish("failed", error=f"{exc.__class__.__name__}: {exc}")

    def _chunk_path(self, unit: WorkUnit) -> Path:
        return self.chunk_dir / f"{unit.key}.npz"

    def save_unit(self, res: UnitResult) -> None:
        """Store one finished unit atomically."""
        def write(p: Path) -> None:
            with open(p, "wb") as fh:
                np.savez(fh, damping=res.damping, frequency_hz=res.frequency_hz,
                         misidentified=res.misidentified,
                         study_hash=np.array(self.hash),
                         timing_labels=np.array(list(res.seconds), dtype=str),
                         timing_seconds=np.array(list(res.seconds.values()), dtype=float))
        atomic_write(self._chunk_path(res.unit), write)

    def load_unit(self, unit: WorkUnit, shape: tuple[int, ...]) -> UnitResult | None:
        """A stored unit of this study, or ``None`` when absent, foreign or damaged.

        A damaged file (truncated, a bad CRC, not an archive, arrays of the wrong shape) is
        treated as missing, so its unit is recomputed; its name is added to :attr:`damaged`.
        """
        path = self._chunk_path(unit)
        if not path.exists() and not path.is_symlink():
            return None
        if path.is_dir() and not path.is_symlink():
            raise StoreError(f"{path} is a directory where the work file of a unit belongs: "
                             "remove it, or choose another --out")
        try:
            if path.is_symlink():  # the tool never writes one: not its work
                raise ValueError("a symbolic link")
            raw = read_bounded(path, _CHUNK_LIMIT)
            with zipfile.ZipFile(io.BytesIO(raw)) as zf:
                # numpy reads each array's bytes without reaching the end of the member,
                # where zipfile would check its CRC: check every member's here
                if zf.testzip() is not None:
                    raise ValueError("bad CRC")
            with np.load(io.BytesIO(raw), allow_pickle=False) as z:
                if str(z["study_hash"]) != self.hash:
                    return None
                damping, freq, wrong = z["damping"], z["frequency_hz"], z["misidentified"]
                seconds = dict(zip(z["timing_labels"].tolist(),
                                   z["timing_seconds"].tolist(), strict=True))
            if damping.shape != shape or freq.shape != shape or wrong.shape != shape \
                    or damping.dtype != np.float64 or freq.dtype != np.float64 \
                    or wrong.dtype != np.bool_:
                raise ValueError("wrong shape")
        except (OSError, ValueError, KeyError, EOFError, ReadError, zipfile.BadZipFile,
                zlib.error):
            self.damaged.append(path.name)
            return None
        return UnitResult(unit, damping, freq, seconds, wrong)

    def write_table(self, name: str, table: pd.DataFrame) -> None:
        """Write one table atomically and record it."""
        write_csv(self.root / name, table)
        self.record(name, len(table))


def claim_outputs(run: RunDirectory, names: dict[str, int | None]) -> None:
    """Record files about to be written into a finished run directory (``name -> rows``).

    Called with the directory locked (:func:`locked`), before the files are written, so that the
    manifest always lists what the tool may replace.

    Raises
    ------
    StoreError
        When one of them is a file of the user's (not listed by the manifest): nothing is
        changed.
    """
    refuse_users_files(run.root, run.manifest, names)
    outputs = run.manifest.setdefault("outputs", {})
    for name, rows in names.items():
        outputs[name] = {} if rows is None else {"rows": rows}
    _write_manifest(run.root, run.manifest)


@contextlib.contextmanager
def locked(run: RunDirectory, command: str | None):
    """Hold ``run``'s lock while a command writes into the finished run directory.

    What a killed command left half-written for the files the manifest lists is removed first.
    """
    lock = RunLock(run.root, command)
    try:
        # the run may have been replaced between reading and locking
        if _manifest_of(run.root) != run.manifest:
            raise StoreError(f"{run.root} changed while it was being read; try again")
        remove_temporaries(run.root, {MANIFEST, *_listed(run.manifest)})
        yield run
    finally:
        lock.release()


__all__ = ["CHUNKS", "CLAIMS", "DIFFERENCES", "LOCK", "MANIFEST", "PROVENANCE", "SUMMARY",
           "TABLES", "TRENDS", "RunDirectory", "RunLock", "RunStore", "StoreError", "claim_outputs",
           "git_state", "holds_complete", "lock_holder", "locked", "nullable_integers", "read_run",
           "refuse_users_files", "remove_temporaries", "study_differences", "utc_now", "versions",
           "write_csv"]
