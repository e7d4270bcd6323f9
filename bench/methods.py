"""The estimators a study can name: the one home of method names and of the plugin contract.

Four kinds of estimator:

* **built-in** — the kernels of :mod:`bench.kernels` (ERA, MSTD and the rest of the family), run
  through :func:`bench.kernels.estimate_poles` so that they share the fast paths;
* **peer** — another library's implementation behind an adapter in :mod:`bench.peers`
  (``pip install 'mstd-bench[peers]'``; the output-only peers koma and oma-python
  ``'mstd-bench[oma-peers]'``);
* **plugin** — a function named in a config's ``[estimate.plugins]`` table, as
  ``"package.module:function"`` (importable) or ``"path/to/file.py:function"`` (relative to the
  config's folder). A file is executed as a module of its own, and the estimator is what
  ``function`` refers to in it afterwards, wherever that was defined (a function it imports
  from a helper module included); validation and every worker resolve it alike;
* **entry point** — a function an installed distribution registers under the entry-point group
  ``mstd_bench.estimators``; usable by name in ``estimate.methods``. An entry point that takes a
  built-in's or a peer's name is ignored, with a warning (:func:`ignored_entry_points`).

The plugin contract
-------------------
An estimator is a function ::

    estimate(y, *, columns, order, dt) -> poles

``y`` is a float64 array of shape ``(R, N)``: a batch of ``R`` records (impulse or free-decay
responses, sample 0 first; with ``estimate.mimo = True`` set on the function, MIMO records of
shape ``(R, N, outputs, inputs)``). ``columns`` is the column count ``c`` of ERA's ``H1`` in the
project's Hankel convention (``H[i, j] = y[i + j]``, ``N - c`` rows, see
:mod:`bench.kernels.hankel`), ``order`` the model order (twice the modes sought) and ``dt`` the
sampling interval in seconds. It returns the discrete-time poles ``z`` of each record as a
complex (or real) array of shape ``(R, m)``, NaN where a pole was not found, or an object with a
``poles`` attribute holding such an array. Pairing with the true modes, failures, statistics,
the Cramér–Rao bound, differences, figures, ``verify`` and ``compare`` then treat it exactly as a
built-in estimator.

Excitation. An estimator takes the records of one family or both, declared by setting
``estimate.excitation`` on the function to ``"impulse"`` (the default, when it is not set),
``"ambient"``, or a tuple of both. A study runs only estimators that take its
``[signal] excitation``; naming another is a config error. An ambient estimator is called as ::

    estimate(y, *, columns, order, dt, lags, references) -> poles

with ``y`` of shape ``(R, N, outputs)`` (stationary output-only records, sample 0 first),
``lags`` the largest correlation lag ``L`` of the study (``2 c + 1`` unless ``[estimate] lags``
sets it) and ``references`` the reference channels as 0-based output indices (a tuple); the
return is as above. An estimator taking both families is called each way for its kind of study.

Each external estimator (plugin, entry point, peer) is given its own copy of the records, and
the built-ins read them read-only, so no estimator's work can change another's input.

A plugin that cannot be imported, whatever its module raises or exits with, is a config error
(exit 2, before any work). One that raises anything, calls ``sys.exit`` or ``os._exit``, or
returns the wrong shape or type, stops the run with one message naming the estimator, the work
unit and what was wrong (:class:`PluginFailure`, exit 1); finished work is kept. Stored work is
keyed by the estimator's identity: the file (its absolute path) or module and the function's
name, the version of the distribution that provides it where there is one, and the SHA-256 of
the named file (where the function is defined in another file, of both files' hashes; other
modules it imports are not covered), so editing a plugin makes a resumed run refuse to mix old
and new work unless ``--force``.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib
import importlib.util
import inspect
import os
import sys
import threading
import traceback
import types
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

from .errors import ExitCode, UserError

if TYPE_CHECKING:  # numpy is imported where poles are checked: the command line reads the names
    import numpy as np

ENTRY_POINT_GROUP = "mstd_bench.estimators"

#: The built-in estimators, by the name a config uses, with what each is.
BUILTIN = {
    "era": "Eigensystem Realization Algorithm (Juang & Pappa 1985)",
    "mstd": "modified sparse time-domain method (Tasker & Chopra), the Note's Eq. 18",
    "ls": "least-squares characteristic polynomial, linear prediction (Prony)",
    "kung": "shift invariance of the left singular subspace of H (Kung 1978)",
    "tls-esprit": "total least squares on the right signal subspace (Roy & Kailath 1989)",
    "mstd-iter": "Cadzow's structured low-rank iterations, then MSTD (Cadzow 1988)",
}
#: The built-in estimators of ambient (output-only) records (:mod:`bench.kernels.ambient`).
AMBIENT = {
    "next-era": "ERA on the records' correlation functions, NExT (James et al. 1993, 1995)",
    "next-mstd": "MSTD on the records' correlation functions, NExT (James et al. 1993, 1995)",
    "ssi-cov": "covariance-driven stochastic subspace identification (Peeters & De Roeck 1999)",
    "ssi-dat": "data-driven stochastic subspace identification (Van Overschee & De Moor 1996)",
}
#: Every built-in estimator's name (the impulse ones, :data:`BUILTIN`, then the ambient ones).
BUILTINS = {**BUILTIN, **AMBIENT}
#: Built-in estimators with a block-Hankel (MIMO) form; ``identify`` runs them jointly over
#: several channels.
BUILTIN_MIMO = ("era", "mstd")
#: The record families (``[signal] excitation``), the first the default.
EXCITATIONS = ("impulse", "ambient")


class PluginFailure(UserError):
    """An external estimator raised or returned something outside the contract (exit 1)."""

    exit_code = ExitCode.FAILED


class MethodError(UserError, ValueError):
    """A method name or plugin specification cannot be resolved; ``str()`` says why."""


@dataclass(frozen=True)
class Method:
    """An estimator a study can run.

    Attributes
    ----------
    name : str
        The name a config uses.
    kind : {"built-in", "peer", "plugin", "entry point"}
    summary : str
        One line: what it is, or where it comes from.
    target : str
        ``module:qualname`` (or ``/absolute/file.py:qualname``, the file named) of the
        function; empty for a built-in.
    version : str or None
        Version of the distribution that provides it, where it has one.
    sha256 : str or None
        SHA-256 of the named file or module's source (with the function's own file, when that
        is another: see :func:`_code_hash`); ``None`` for a built-in, whose code is covered by
        :data:`bench.kernels.KERNEL_VERSION`.
    mimo : bool
        Whether it accepts MIMO records ``(R, N, outputs, inputs)``.
    excitations : tuple of str
        The record families it takes (:data:`EXCITATIONS`); not part of its identity.
    """

    name: str
    kind: str
    summary: str
    target: str = ""
    version: str | None = None
    sha256: str | None = None
    mimo: bool = False
    excitations: tuple[str, ...] = ("impulse",)

    @property
    def builtin(self) -> bool:
        """Whether it is one of this tool's kernels."""
        return self.kind == "built-in"

    def identity(self) -> dict:
        """What determines this estimator's results, for the study hash and the manifest."""
        return {"name": self.name, "kind": self.kind, "target": self.target,
                "version": self.version, "sha256": self.sha256}


def builtin(name: str) -> Method:
    """The built-in estimator ``name`` (a key of :data:`BUILTINS`)."""
    return Method(name, "built-in", BUILTINS[name], mimo=name in BUILTIN_MIMO,
                  excitations=("ambient",) if name in AMBIENT else ("impulse",))


def _excitations(value) -> tuple[str, ...] | None:
    """A declared ``estimate.excitation`` as a tuple of families, ``None`` if it is not one."""
    given = (value,) if isinstance(value, str) else value
    if not isinstance(given, tuple | list) or not given or any(
            not isinstance(v, str) or v not in EXCITATIONS for v in given):
        return None
    return tuple(dict.fromkeys(given))


# --------------------------------------------------------------------------- untrusted code
#
# An external estimator's code (its module or file when it is imported, its function when it
# is called) may do anything: every way it can end is turned into one message here.

#: Characters of an estimator's own error message kept in a report.
_MESSAGE_CHARS = 500
#: Largest plugin file executed (a source file is a few kilobytes).
_PLUGIN_LIMIT = 16 * 2**20
_REAL_EXIT = os._exit
_running = threading.local()  # .pid: set while this thread runs an estimator's code
_WORKER = False


class _Exited(BaseException):
    """An estimator's code called ``os._exit(code)`` (see :func:`_untrusted`)."""

    def __init__(self, code):
        super().__init__(code)
        self.code = code


def _guarded_exit(code):
    if getattr(_running, "pid", None) == os.getpid():
        raise _Exited(code)
    _REAL_EXIT(code)


@contextlib.contextmanager
def _untrusted():
    """Run an estimator's code in this thread with its ``os._exit`` raising :class:`_Exited`.

    ``os._exit`` (also reached as ``posix._exit``) would end this process (the run itself, or
    a worker) with no word of who ended it. Only the calling thread of this process is guarded:
    the estimator's own threads, a process it forks and every other thread exit as usual.
    """
    for module in (os, sys.modules.get("posix"), sys.modules.get("nt")):
        if getattr(module, "_exit", None) is _REAL_EXIT:
            module._exit = _guarded_exit
    outer = getattr(_running, "pid", None)
    _running.pid = os.getpid()
    try:
        yield
    finally:
        _running.pid = outer


def worker_process() -> None:
    """Declare this process a run's worker (its initialiser calls this).

    A worker leaves interrupts to its parent, so a ``KeyboardInterrupt`` raised while an
    estimator runs there is the estimator's own doing, a failure like any other.
    """
    global _WORKER
    _WORKER = True


def _is_interrupt(exc: BaseException) -> bool:
    """Whether ``exc``, met while an estimator ran, is this process being interrupted.

    Under the command line a signal arrives as :class:`bench.interrupts.Interrupted` (its
    handler's), so a bare ``KeyboardInterrupt`` there is the estimator's own doing; elsewhere
    (a library caller's Ctrl-C is Python's own) it cannot be told apart and is an interrupt.
    """
    from . import interrupts

    return (isinstance(exc, KeyboardInterrupt) and not _WORKER
            and threading.current_thread() is threading.main_thread()
            and (isinstance(exc, interrupts.Interrupted) or not interrupts.installed()))


def _safe(fn: Callable[[], object], fallback: str) -> str:
    """``str(fn())``, or ``fallback`` whatever the user's ``__str__`` or ``__repr__`` does."""
    try:
        with _untrusted():
            return str(fn())
    except BaseException as exc:  # noqa: BLE001 (it may raise, or exit, as anything the user wrote)
        if _is_interrupt(exc):
            raise
        return fallback


def _ending(exc: BaseException, raised: str = "raised ") -> str:
    """How an estimator's code ended, in words, with where in its code.

    ``raised ValueError: ...``, ``called sys.exit(0)`` and the like: one line whatever the
    exception does (a message over several lines, or a ``__str__`` that raises), with at most
    :data:`_MESSAGE_CHARS` of its message; ``raised`` is put before an exception's name.
    """
    if isinstance(exc, SystemExit | _Exited):
        how = "sys.exit" if isinstance(exc, SystemExit) else "os._exit"
        return f"called {how}({_safe(lambda: repr(exc.code), '...')}){_where(exc)}"
    message = " ".join(_safe(lambda: exc, "<its message cannot be shown>").split())
    if len(message) > _MESSAGE_CHARS:
        message = message[:_MESSAGE_CHARS] + " ..."
    name = _safe(lambda: type(exc).__name__, "an exception")
    return f"{raised}{name}{': ' + message if message else ''}{_where(exc)}"


def _where(exc: BaseException) -> str:
    """`` (at file:line in function)`` of the innermost frame of ``exc``'s traceback.

    Frames of this module and of the import machinery are not the user's code: skipped.
    """
    machinery = str(Path(importlib.__file__).parent)
    try:
        frames = [f for f in traceback.extract_tb(exc.__traceback__)
                  if f.filename != __file__ and not f.filename.startswith(("<", machinery))]
    except Exception:  # noqa: BLE001 (a frame of the user's code that cannot be read)
        return ""
    if not frames:
        return ""
    f = frames[-1]
    return f" (at {Path(f.filename).name}:{f.lineno} in {f.name})"


# --------------------------------------------------------------------------- resolving


def _sha256(path: str | None) -> str | None:
    if not path:
        return None
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def _source_file(obj) -> str | None:
    """The source file that defines ``obj`` (``None`` for compiled code or a callable object)."""
    try:
        return inspect.getsourcefile(inspect.unwrap(obj))
    except (TypeError, ValueError):
        return None


def _code_hash(named: str | None, fn: Callable) -> str | None:
    """The hash that keys an estimator's stored work: of the file its specification names.

    Where the function is defined in another file (the named file imports it), that file is
    covered too: the hash is then that of the two files' hashes.
    """
    files = [*dict.fromkeys(p for p in (named, _source_file(fn)) if p)]
    digests = [d for d in map(_sha256, files) if d]
    if len(digests) <= 1:
        return digests[0] if digests else None
    return hashlib.sha256(" ".join(digests).encode()).hexdigest()


def _distribution_version(module_name: str) -> str | None:
    from importlib import metadata

    top = module_name.split(".")[0]
    for dist in metadata.packages_distributions().get(top, []):
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            continue
    return None


def _split(spec: str, what: str) -> tuple[str, str]:
    where, sep, qualname = spec.rpartition(":")
    if not sep or not where or not qualname or not all(p.isidentifier()
                                                       for p in qualname.split(".")):
        raise MethodError(f"{what} = {spec!r}: expected 'package.module:function' or "
                          "'path/to/file.py:function'")
    return where, qualname


def _is_file(where: str) -> bool:
    """Whether a specification's module part names a file (else an importable module)."""
    return where.endswith(".py") or "/" in where or "\\" in where


def _attribute(module, qualname: str):
    """What the dotted ``qualname`` refers to in ``module`` (``AttributeError`` if nothing)."""
    obj = module
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


def _file_module(path: Path):
    """The module that executing the plugin file ``path`` makes, and the hash of what ran.

    One module per path and content, under an internal name of its own: the file is read once
    and exactly those bytes are hashed and executed (nothing is written beside it, no
    ``__pycache__``), here or in any worker, so the function is the one the file's code binds.
    """
    from .files import read_bounded

    source = read_bounded(path, _PLUGIN_LIMIT)  # ReadError for the caller to report
    digest = hashlib.sha256(source).hexdigest()
    name = f"mstd_bench_plugin_{hashlib.sha256(str(path).encode()).hexdigest()[:12]}"
    cached = sys.modules.get(name)
    if cached is not None and getattr(cached, "__mstd_bench_sha256__", None) == digest:
        return cached, digest
    module = types.ModuleType(name)
    module.__file__ = str(path)
    module.__spec__ = importlib.util.spec_from_loader(name, loader=None, origin=str(path))
    sys.modules[name] = module  # as an import does: dataclasses and pickle look it up
    try:
        code = compile(source, str(path), "exec", dont_inherit=True)
        with _untrusted():
            exec(code, module.__dict__)
    except BaseException:
        if sys.modules.get(name) is module:
            del sys.modules[name]
        raise
    module.__mstd_bench_sha256__ = digest
    return module, digest


class _Loaded(NamedTuple):
    fn: Callable
    target: str  # ``/absolute/file.py:qualname`` for a file, the specification for a module
    label: str  # the file or module, for messages
    sha256: str | None  # see _code_hash
    mimo: bool
    excitations: tuple[str, ...]


def _load(where: str, qualname: str, base: Path, what: str, spec: str) -> _Loaded:
    """The function a specification names, with what identifies it.

    The one resolution of a specification: validation and every worker run it alike, so the
    function that was validated is the function that runs. A file is executed as a module of
    its own and the function is what ``qualname`` refers to in it afterwards (wherever it was
    defined); a module is imported by name.

    Raises
    ------
    MethodError
        When the file or module cannot be used, whatever its code raised or exited with.
    """
    from .files import ReadError

    is_file = _is_file(where)
    if is_file:
        path = (base / where).resolve()
        if not path.is_file():
            raise MethodError(f"{what} = {spec!r}: {path} is not a file")
        if path.suffix != ".py":
            raise MethodError(f"{what} = {spec!r}: {path} is not a Python file (a plugin "
                              "file's name ends in .py)")
        label = str(path)
    else:
        label = where

    def refused(exc: BaseException, doing: str) -> MethodError:
        if _is_interrupt(exc):
            raise exc
        return MethodError(f"{what} = {spec!r} {doing}: {_ending(exc, raised='')}")

    try:
        if is_file:
            module, _ = _file_module(path)
            named = label
        else:
            with _untrusted():
                module = importlib.import_module(where)
            named = _source_file(module)
    except ReadError as exc:
        raise MethodError(f"{what} = {spec!r}: {label} {exc.reason}") from None
    except BaseException as exc:  # noqa: BLE001 (any ending of the user's module is refused)
        raise refused(exc, "cannot be imported") from None
    try:
        with _untrusted():
            fn = _attribute(module, qualname)
            mimo = getattr(fn, "mimo", False) is True
            declared = getattr(fn, "excitation", "impulse")
    except AttributeError:
        raise MethodError(f"{what} = {spec!r}: {label} has no attribute {qualname!r}") from None
    except BaseException as exc:  # noqa: BLE001 (a module's __getattr__ is the user's code)
        raise refused(exc, f"cannot be read ({qualname})") from None
    if not callable(fn):
        raise MethodError(f"{what} = {spec!r}: {qualname} in {label} is not callable")
    excitations = _excitations(declared)
    if excitations is None:
        raise MethodError(f"{what} = {spec!r}: {qualname}.excitation = {declared!r}: must be "
                          f"one of {', '.join(map(repr, EXCITATIONS))} or a tuple of them")
    return _Loaded(fn, f"{path}:{qualname}" if is_file else spec, label,
                   _code_hash(named, fn), mimo, excitations)


def plugin(name: str, spec: str, base: Path, kind: str = "plugin",
           version: str | None = None, what: str | None = None) -> Method:
    """Resolve a plugin specification (importing it now), or raise :class:`MethodError`.

    ``what`` names the specification in a message (default: its config field, or the entry
    point).
    """
    what = what or (f"estimate.plugins.{name}" if kind == "plugin" else f"entry point {name!r}")
    where, qualname = _split(spec, what)
    loaded = _load(where, qualname, base, what, spec)
    if version is None and kind == "plugin" and not _is_file(where):
        version = _distribution_version(where)
    origin = f"file {loaded.label}" if _is_file(where) else where
    return Method(name, kind, f"{origin} ({'version ' + version if version else 'no version'})",
                  target=loaded.target, version=version, sha256=loaded.sha256,
                  mimo=loaded.mimo, excitations=loaded.excitations)


def _reserved() -> set[str]:
    """Names an entry point cannot take: those of the built-in estimators and the peers."""
    return {*BUILTINS, *_peers()}


def _entry_points() -> dict:
    """The installed entry points of :data:`ENTRY_POINT_GROUP`, by name.

    Those that take a reserved name are left out (see :func:`ignored_entry_points`).
    """
    from importlib import metadata

    reserved = _reserved()
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)
            if ep.name not in reserved}


def ignored_entry_points() -> list[str]:
    """A warning for each installed entry point ignored because it takes a reserved name."""
    from importlib import metadata

    reserved = _reserved()
    return [f"entry point {ep.name!r} ({ep.value}"
            + (f", from {ep.dist.name} {ep.dist.version}" if ep.dist else "")
            + f") is ignored: {ep.name!r} is "
            + ("a built-in estimator's name" if ep.name in BUILTINS else "a peer's name")
            for ep in metadata.entry_points(group=ENTRY_POINT_GROUP) if ep.name in reserved]


def _peers() -> dict:
    try:
        from . import peers
    except ImportError:
        return {}
    return peers.PEERS


def resolve(name: str, plugins: Mapping[str, str] | None = None,
            base: Path | None = None) -> Method:
    """The estimator ``name`` names in a study whose config has ``plugins``.

    Raises
    ------
    MethodError
        For an unknown name (with a did-you-mean hint), a peer whose package is not installed,
        or a plugin that cannot be imported.
    """
    plugins = plugins or {}
    base = Path.cwd() if base is None else Path(base)
    if name in BUILTINS:
        return builtin(name)
    if name in plugins:
        return plugin(name, plugins[name], base)
    peers = _peers()
    if name in peers:
        from importlib import metadata

        from . import peers as peers_module

        peer = peers[name]
        if not peers_module.available(name):
            needs = " and ".join(dict.fromkeys((peer.pypi, *peer.requires)))
            raise MethodError(f"{name!r} needs {needs}: pip install 'mstd-bench[{peer.extra}]'")
        version = metadata.version(peer.pypi)
        return Method(name, "peer", f"{peer.summary}, {peer.pypi} {version}",
                      target=f"bench.peers:{peer.estimate.__name__}", version=version,
                      sha256=_sha256(peers_module.__file__), excitations=peer.excitations)
    eps = _entry_points()
    if name in eps:
        ep = eps[name]
        return plugin(name, ep.value, base, kind="entry point",
                      version=ep.dist.version if ep.dist else None)
    import difflib

    known = [*BUILTINS, *peers, *eps, *plugins]
    hint = difflib.get_close_matches(str(name), known, n=1)
    raise MethodError(f"unknown method {name!r}; known: {', '.join(known)}"
                      + (f" (did you mean {hint[0]!r}?)" if hint else "")
                      + "; a plugin of your own goes in [estimate.plugins]")


class Entry(NamedTuple):
    """One row of :func:`catalogue`."""

    method: Method | None  # None when it cannot be used (``status`` says why)
    name: str
    kind: str  # as Method.kind
    status: str  # "available", or why not


def catalogue(plugins: Mapping[str, str] | None = None,
              base: Path | None = None) -> list[Entry]:
    """Every estimator this installation knows, each once.

    ``method`` is ``None`` (and ``status`` says why) for a peer whose package is missing, or a
    plugin or entry point that does not import. An entry point that takes a built-in's or a
    peer's name is not listed (see :func:`ignored_entry_points`).
    """
    plugins = plugins or {}
    peers = _peers()
    rows = [Entry(builtin(n), n, "built-in", "available") for n in BUILTINS]
    for name in dict.fromkeys([*peers, *_entry_points(), *plugins]):
        kind = "plugin" if name in plugins else "peer" if name in peers else "entry point"
        try:
            rows.append(Entry(resolve(name, plugins, base), name, kind, "available"))
        except MethodError as exc:
            rows.append(Entry(None, name, kind, str(exc)))
    return rows


# --------------------------------------------------------------------------- running


@functools.lru_cache(maxsize=64)
def _function(method: Method) -> Callable:
    """The function of an external estimator, loaded once per process as validation loaded it.

    It is checked to be the code the study was keyed by.
    """
    where, qualname = method.target.rsplit(":", 1)
    loaded = _load(where, qualname, Path.cwd(), f"estimator {method.name!r}", method.target)
    if method.sha256 is not None and loaded.sha256 != method.sha256:
        raise PluginFailure(f"estimator {method.name!r} ({method.target}): its source file "
                            "changed since the run started; re-run to start afresh with --force")
    return loaded.fn


def call(method: Method, y: np.ndarray, columns: int, order: int, dt: float,
         ambient: dict | None = None) -> np.ndarray:
    """Poles of ``y`` by the external estimator ``method``, checked against the contract.

    The estimator is given its own copy of the records: whatever it does to it, no other
    estimator sees. ``ambient`` (``lags``, ``references``) is passed on as keywords for ambient
    records (the module docstring's contract).

    Returns
    -------
    ndarray, complex, shape (R, m)

    Raises
    ------
    PluginFailure
        When the estimator cannot be loaded, raises anything, exits (``sys.exit``,
        ``os._exit``), or returns anything but an (R, m) numeric array (or an object whose
        ``poles`` is one). An interrupt of this process (Ctrl-C, SIGTERM) propagates as such.
    """
    import numpy as np

    who = f"estimator {method.name!r} ({method.target})"
    try:
        fn = _function(method)
    except MethodError as exc:  # it validated in the parent but does not load here
        raise PluginFailure(str(exc)) from None
    records = np.array(y, dtype=float, order="C", copy=True)
    try:
        with _untrusted():
            out = fn(records, columns=columns, order=order, dt=dt, **(ambient or {}))
    except BaseException as exc:  # noqa: BLE001 (the user's code: any ending is reported)
        if _is_interrupt(exc):
            raise
        raise PluginFailure(f"{who} {_ending(exc)}") from None
    try:
        with _untrusted():
            poles = np.asarray(getattr(out, "poles", out))
    except BaseException as exc:  # noqa: BLE001 (a returned object's attributes are its code)
        if _is_interrupt(exc):
            raise
        raise PluginFailure(f"{who} returned something that is not an array of poles "
                            f"(reading it {_ending(exc)})") from None
    rows = y.shape[0]
    if poles.ndim != 2 or poles.shape[0] != rows:
        raise PluginFailure(f"{who} returned poles of shape {poles.shape} for {rows} records; "
                            f"expected ({rows}, m)")
    if poles.dtype.kind not in "fc":
        raise PluginFailure(f"{who} returned poles of dtype {poles.dtype}; expected complex "
                            "(or real) floating point")
    return poles.astype(complex)


def estimate_all(y: np.ndarray, columns: int, order: int, dt: float, methods: tuple[str, ...],
                 external: tuple[Method, ...], algorithm: str = "fast",
                 clock: Callable[[], float] | None = None, ambient: dict | None = None
                 ) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """Poles of every method in ``methods``, and the seconds each computation took.

    The built-in estimators go through :func:`bench.kernels.estimate_poles` (on the fast path
    ERA, MSTD, Kung and TLS-ESPRIT share one Gram matrix and subspace, and are timed as one
    computation, e.g. ``"era+mstd"``); each external estimator is called through :func:`call`.
    For ambient records ``y`` (R, N, outputs), ``ambient`` holds ``lags`` (``L``) and
    ``references`` (0-based output indices, ``None`` for all): the built-in correlation methods
    share one correlation pass (:func:`bench.kernels.ambient.estimate_ambient`, timed as one
    computation, e.g. ``"next-era+next-mstd"``) and SSI-dat is timed on its own.

    Returns
    -------
    poles : dict
        Method -> complex array (R, m).
    seconds : dict
        Computation label (a method name, or ``"era+mstd"``) -> seconds.
    """
    import time

    from .kernels import SHARED, estimate_poles

    clock = clock or time.perf_counter
    y = y.view()
    y.flags.writeable = False  # the records as drawn, for every estimator (see call)
    by_name = {m.name: m for m in external}
    if ambient is not None:
        return _estimate_ambient(y, columns, order, dt, methods, by_name, algorithm, clock,
                                 ambient)
    shared = tuple(m for m in methods if m in SHARED) if algorithm == "fast" else ()
    groups = ([shared] if len(shared) > 1 else []) + [(m,) for m in methods if m not in shared
                                                      or len(shared) == 1]
    poles, seconds = {}, {}
    for group in groups:
        t0 = clock()
        if group[0] in by_name:
            poles[group[0]] = call(by_name[group[0]], y, columns, order, dt)
        else:
            poles.update({k: v.poles for k, v in
                          estimate_poles(y, columns, order, group, algorithm).items()})
        seconds["+".join(group)] = clock() - t0
    return {m: poles[m] for m in methods}, seconds


def _estimate_ambient(y, columns, order, dt, methods, by_name, algorithm, clock, ambient):
    """:func:`estimate_all` on ambient records."""
    from .kernels.ambient import ON_CORRELATIONS, estimate_ambient

    shared = tuple(m for m in methods if m in ON_CORRELATIONS and m not in by_name)
    groups = ([shared] if shared else []) + [(m,) for m in methods if m not in shared]
    poles, seconds = {}, {}
    for group in groups:
        t0 = clock()
        if group[0] in by_name:
            poles[group[0]] = call(by_name[group[0]], y, columns, order, dt, ambient)
        else:
            poles.update({k: v.poles for k, v in estimate_ambient(
                y, columns, order, group, ambient["references"], ambient["lags"],
                algorithm).items()})
        seconds["+".join(group)] = clock() - t0
    return {m: poles[m] for m in methods}, seconds


__all__ = ["AMBIENT", "BUILTIN", "BUILTINS", "BUILTIN_MIMO", "ENTRY_POINT_GROUP", "EXCITATIONS",
           "Entry", "Method", "MethodError", "PluginFailure", "builtin", "call", "catalogue",
           "estimate_all", "ignored_entry_points", "plugin", "resolve", "worker_process"]
