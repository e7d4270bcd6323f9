"""The estimators a study can name: the one home of method names and of the plugin contract.

Four kinds of estimator:

* **built-in** — the kernels of :mod:`bench.kernels` (ERA, MSTD and the rest of the family), run
  through :func:`bench.kernels.estimate_poles` so that they share the fast paths;
* **peer** — another library's implementation behind an adapter in :mod:`bench.peers`
  (``pip install 'mstd-bench[peers]'``);
* **plugin** — a function named in a config's ``[estimate.plugins]`` table, as
  ``"package.module:function"`` (importable) or ``"path/to/file.py:function"`` (relative to the
  config's folder);
* **entry point** — a function an installed distribution registers under the entry-point group
  ``mstd_bench.estimators``; usable by name in ``estimate.methods``.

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

A plugin that cannot be imported is a config error (exit 2, before any work). One that raises, or
returns the wrong shape or type, stops the run with one message naming the estimator, the work
unit and what was wrong (:class:`PluginFailure`, exit 1); finished work is kept. Stored work is
keyed by the estimator's identity (``module:qualname``, its distribution's version where it has
one, and a hash of its source file), so editing a plugin makes a resumed run refuse to mix old
and new work unless ``--force``.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import importlib.util
import inspect
import sys
import traceback
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from .errors import UserError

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
#: Built-in estimators with a block-Hankel (MIMO) form; ``identify`` runs them jointly over
#: several channels.
BUILTIN_MIMO = ("era", "mstd")


class PluginFailure(UserError):
    """An external estimator raised or returned something outside the contract (exit 1)."""

    exit_code = 1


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
        ``module:qualname`` (or ``/absolute/file.py:qualname``) of the function; empty for a
        built-in.
    version : str or None
        Version of the distribution that provides it, where it has one.
    sha256 : str or None
        Hash of the source file that defines it (``None`` for a built-in, whose code is covered
        by :data:`bench.kernels.KERNEL_VERSION`).
    mimo : bool
        Whether it accepts MIMO records ``(R, N, outputs, inputs)``.
    """

    name: str
    kind: str
    summary: str
    target: str = ""
    version: str | None = None
    sha256: str | None = None
    mimo: bool = False

    @property
    def builtin(self) -> bool:
        """Whether it is one of this tool's kernels."""
        return self.kind == "built-in"

    def identity(self) -> dict:
        """What determines this estimator's results, for the study hash and the manifest."""
        return {"name": self.name, "kind": self.kind, "target": self.target,
                "version": self.version, "sha256": self.sha256}


def builtin(name: str) -> Method:
    """The built-in estimator ``name`` (a key of :data:`BUILTIN`)."""
    return Method(name, "built-in", BUILTIN[name], mimo=name in BUILTIN_MIMO)


# --------------------------------------------------------------------------- resolving


def _sha256(path: str | None) -> str | None:
    if not path:
        return None
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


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


def _attribute(module, qualname: str, what: str, spec: str) -> Callable:
    obj = module
    for part in qualname.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise MethodError(f"{what} = {spec!r}: {module.__name__} has no attribute "
                              f"{qualname!r}") from None
    if not callable(obj):
        raise MethodError(f"{what} = {spec!r}: {qualname} is not callable")
    return obj


def _file_module(path: Path, digest: str | None):
    """Import a plugin file under a name of its own (one per path and content)."""
    name = f"mstd_bench_plugin_{hashlib.sha256(str(path).encode()).hexdigest()[:12]}"
    if name in sys.modules and getattr(sys.modules[name], "__mstd_bench_sha256__", None) == digest:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    module.__mstd_bench_sha256__ = digest
    return module


def _import(where: str, base: Path, what: str, spec: str):
    """The module a plugin specification names, and the source file of that module."""
    is_file = where.endswith(".py") or "/" in where or "\\" in where
    try:
        if is_file:
            path = (base / where).resolve()
            if not path.is_file():
                raise MethodError(f"{what} = {spec!r}: {path} is not a file")
            return _file_module(path, _sha256(str(path))), str(path)
        module = importlib.import_module(where)
    except MethodError:
        raise
    except Exception as exc:  # noqa: BLE001 (any error in the user's module is a config error)
        raise MethodError(f"{what} = {spec!r} cannot be imported: {exc.__class__.__name__}: "
                          f"{exc}") from None
    try:
        source = inspect.getsourcefile(module)
    except TypeError:
        source = None
    return module, source


def plugin(name: str, spec: str, base: Path, kind: str = "plugin",
           version: str | None = None) -> Method:
    """Resolve a plugin specification (importing it now), or raise :class:`MethodError`."""
    what = f"estimate.plugins.{name}" if kind == "plugin" else f"entry point {name!r}"
    where, qualname = _split(spec, what)
    module, source = _import(where, base, what, spec)
    fn = _attribute(module, qualname, what, spec)
    try:
        source = inspect.getsourcefile(inspect.unwrap(fn)) or source
    except TypeError:
        pass
    target = f"{source}:{qualname}" if where.endswith(".py") or "/" in where else spec
    if version is None and kind == "plugin" and not where.endswith(".py"):
        version = _distribution_version(where)
    origin = "file " + str(source) if target.startswith("/") else where
    return Method(name, kind, f"{origin} ({'version ' + version if version else 'no version'})",
                  target=target, version=version, sha256=_sha256(source),
                  mimo=bool(getattr(fn, "mimo", False)))


def _entry_points() -> dict:
    from importlib import metadata

    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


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
    if name in BUILTIN:
        return builtin(name)
    if name in plugins:
        return plugin(name, plugins[name], base)
    peers = _peers()
    if name in peers:
        from importlib import metadata

        from . import peers as peers_module

        peer = peers[name]
        if not peers_module.available(name):
            raise MethodError(f"{name!r} needs the {peer.distribution} package: pip install "
                              "'mstd-bench[peers]'")
        version = metadata.version(peer.distribution)
        return Method(name, "peer", f"{peer.summary}, {peer.distribution} {version}",
                      target=f"bench.peers:{peer.estimate.__name__}", version=version,
                      sha256=_sha256(peers_module.__file__))
    eps = _entry_points()
    if name in eps:
        ep = eps[name]
        return plugin(name, ep.value, base, kind="entry point",
                      version=ep.dist.version if ep.dist else None)
    import difflib

    known = [*BUILTIN, *peers, *eps, *plugins]
    hint = difflib.get_close_matches(str(name), known, n=1)
    raise MethodError(f"unknown method {name!r}; known: {', '.join(known)}"
                      + (f" (did you mean {hint[0]!r}?)" if hint else "")
                      + "; a plugin of your own goes in [estimate.plugins]")


def catalogue(plugins: Mapping[str, str] | None = None,
              base: Path | None = None) -> list[tuple[Method | None, str, str]]:
    """Every estimator this installation knows: ``(method or None, name, status)`` rows.

    ``method`` is ``None`` (and ``status`` says why) for a peer whose package is missing or a
    plugin that does not import.
    """
    rows: list[tuple[Method | None, str, str]] = [(builtin(n), n, "available") for n in BUILTIN]
    names = [*_peers(), *_entry_points(), *(plugins or {})]
    for name in dict.fromkeys(names):
        try:
            rows.append((resolve(name, plugins, base), name, "available"))
        except MethodError as exc:
            rows.append((None, name, str(exc)))
    return rows


# --------------------------------------------------------------------------- running


@functools.lru_cache(maxsize=64)
def _function(method: Method) -> Callable:
    """The function of an external estimator, imported once per process.

    It is checked to be the code the study was keyed by.
    """
    where, qualname = method.target.rsplit(":", 1)
    if where.endswith(".py"):
        module = _file_module(Path(where), method.sha256)
        source = where
    else:
        module = importlib.import_module(where)
        source = inspect.getsourcefile(module)
    fn = _attribute(module, qualname, f"estimator {method.name!r}", method.target)
    try:
        source = inspect.getsourcefile(inspect.unwrap(fn)) or source
    except TypeError:
        pass
    if method.sha256 is not None and _sha256(source) != method.sha256:
        raise PluginFailure(f"estimator {method.name!r} ({method.target}): its source file "
                            "changed since the run started; re-run to start afresh with --force")
    return fn


def _where(exc: BaseException) -> str:
    """``file:line in function`` of the innermost frame of ``exc``'s traceback."""
    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return ""
    f = frames[-1]
    return f" (at {Path(f.filename).name}:{f.lineno} in {f.name})"


def call(method: Method, y: np.ndarray, columns: int, order: int, dt: float) -> np.ndarray:
    """Poles of ``y`` by the external estimator ``method``, checked against the contract.

    Returns
    -------
    ndarray, complex, shape (R, m)

    Raises
    ------
    PluginFailure
        When the estimator raises or returns anything but an (R, m) numeric array (or an object
        whose ``poles`` is one).
    """
    import numpy as np

    who = f"estimator {method.name!r} ({method.target})"
    fn = _function(method)
    try:
        out = fn(y, columns=columns, order=order, dt=dt)
    except Exception as exc:  # noqa: BLE001 (the user's code: any error is reported, not shown)
        raise PluginFailure(f"{who} raised {exc.__class__.__name__}: {exc}{_where(exc)}") from None
    poles = getattr(out, "poles", out)
    if not isinstance(poles, np.ndarray):
        try:
            poles = np.asarray(poles)
        except (ValueError, TypeError) as exc:
            raise PluginFailure(f"{who} returned something that is not an array of poles "
                                f"({exc})") from None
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
                 clock: Callable[[], float] | None = None
                 ) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """Poles of every method in ``methods``, and the seconds each computation took.

    The built-in estimators go through :func:`bench.kernels.estimate_poles` (on the fast path
    ERA, MSTD, Kung and TLS-ESPRIT share one Gram matrix and subspace, and are timed as one
    computation, e.g. ``"era+mstd"``); each external estimator is called through :func:`call`.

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
    by_name = {m.name: m for m in external}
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


__all__ = ["BUILTIN", "BUILTIN_MIMO", "ENTRY_POINT_GROUP", "Method", "MethodError",
           "PluginFailure", "builtin", "call", "catalogue", "estimate_all", "plugin", "resolve"]
