"""Study configuration: TOML -> frozen, validated dataclasses. Nothing else reads TOML.

Every field is checked before any work starts; a bad one raises :class:`ConfigError` naming the
field, the value and the rule. See ``configs/fig1.toml`` for the schema.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import hashlib
import itertools
import json
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import UserError
from .files import CONFIG_LIMIT, ReadError, read_bounded
from .kernels import KERNEL_VERSION
from .kernels.hankel import column_range, column_rule
from .methods import AMBIENT, BUILTINS, EXCITATIONS, Method, MethodError, builtin, resolve
from .noise import KINDS, WHITE, NoiseModel, NoiseModelError
from .pairing import PAIRINGS
from .rules import integer_problem
from .signals import Mode, SignalModel

#: Version of the stored per-realisation work and tables; part of the config hash, so work
#: stored by an incompatible version is never mixed in.
FORMAT_VERSION = 2

#: Fields that ``[sweep.axes]`` may sweep, besides ``modes.K.amplitude|frequency|damping``.
AXES = ("samples", "dt", "order", "noise.phi")
#: The swept fields whose values are integers (the others are real numbers).
INTEGER_AXES = ("samples", "order")
MAX_POINTS = 10_000
#: Linear-algebra paths: "fast" (structured Gram + filtered subspace iteration, exact to its
#: convergence test, plain-SVD fallback), "svd" (batched LAPACK SVD), "loop" (one full SVD per
#: realisation: the plain baseline).
ALGORITHMS = ("fast", "svd", "loop")
FREQUENCY_UNITS = ("rad/s", "Hz")
DEFAULT_CHUNK = 250
MAX_RESULT_BYTES = 8 * 2**30
#: Largest record (one realisation at every SNR, with its noise) a study may hold at once.
MAX_RECORD_BYTES = 2**30
#: Most work units a study may have (each is a file and a task).
MAX_UNITS = 1_000_000
#: Longest SNR reference (``[noise] snr_samples``) in samples times channels, whatever the
#: records: the longest record one SNR of a study may hold (``MAX_RECORD_BYTES`` of it and its
#: noise). It is checked first; a reference is also at most the study's longest record.
MAX_REFERENCE = MAX_RECORD_BYTES // 16


class ConfigError(UserError, ValueError):
    """A config field or option has a bad value. ``str()`` is the one-line user message."""

    def __init__(self, field: str, value: Any, rule: str, source: str | None = None):
        self.field, self.value, self.rule, self.source = field, value, rule, source
        where = f"{source}: " if source else ""
        if field == "<file>":  # the file itself: its path is the value
            message = f"{value}: {rule}"
        elif rule == "missing" or value is None and rule.startswith("missing"):
            message = f"{where}{field}: {rule} (required)"
        else:
            message = f"{where}{field} = {_shown(value)}: {rule}"
        super().__init__(message)


def _shown(value: Any) -> str:
    """A value as a message shows it: numbers as plain Python numbers, not numpy reprs."""
    if isinstance(value, np.generic):
        value = value.item()
    return repr(value)


@dataclass(frozen=True)
class Axis:
    """One swept field of ``[sweep.axes]``: its name, exactly as written, and its values."""

    field: str
    values: tuple[float | int, ...]


@dataclass(frozen=True)
class Sweep:
    """The Monte Carlo grid: column counts x SNRs, ``realisations`` noise draws from ``seed``.

    ``fractions`` is set when the column counts were given relative to the record length
    (``columns = {fractions = [...]}``: ``c = round(fraction * N)``); ``columns`` then holds
    the resolved counts.
    """

    columns: tuple[int, ...]
    snr_db: tuple[float, ...]
    realisations: int
    seed: int
    fractions: tuple[float, ...] | None = None


@dataclass(frozen=True)
class Estimate:
    """Which estimators run, at which model order (twice the number of modes sought).

    ``plugins`` are the config's ``[estimate.plugins]`` (name -> specification, file paths made
    absolute); ``external`` the resolved non-built-in estimators among ``methods``, whose
    identities key the stored work; ``pairing`` the rule that pairs poles with the true modes
    (:data:`bench.pairing.PAIRINGS`). Ambient studies only: ``references``, the reference
    channels (0-based output indices; ``None``: every output), and ``lags``, the largest
    correlation lag ``L`` (``None``: ``2 c + 1`` at each column count ``c``).
    """

    methods: tuple[str, ...]
    order: int
    algorithm: str = "fast"
    reference: str = "mstd"
    plugins: tuple[tuple[str, str], ...] = ()
    external: tuple[Method, ...] = ()
    pairing: str = PAIRINGS[0]
    references: tuple[int, ...] | None = None
    lags: int | None = None

    def lag_count(self, columns: int) -> int:
        """``L`` at column count ``columns`` (ambient studies)."""
        return 2 * columns + 1 if self.lags is None else self.lags

    def method(self, name: str) -> Method:
        """The resolved estimator ``name`` (built-in or external)."""
        for m in self.external:
            if m.name == name:
                return m
        return builtin(name)


@dataclass(frozen=True)
class RunSettings:
    """Execution settings; they never change a result."""

    jobs: int = 2
    chunk: int = DEFAULT_CHUNK


@dataclass(frozen=True)
class Config:
    """A validated study.

    A study with ``[sweep.axes]`` has ``axes`` and one plain study per combination of their
    values in ``points`` (the Cartesian product, the last axis varying fastest); its own
    signal, order and column counts are those of the first point. A plain study has neither.
    """

    name: str
    signal: SignalModel
    sweep: Sweep
    estimate: Estimate
    run: RunSettings
    noise: NoiseModel = WHITE
    axes: tuple[Axis, ...] = ()
    points: tuple[Config, ...] = ()
    #: ``[noise] snr_samples``: the SNR's reference length (samples whose mean power defines
    #: it), ``None`` for the record's own length (the Note's definition).
    snr_samples: int | None = None

    @property
    def n_points(self) -> int:
        """Scenario points of the study (1 for a plain study)."""
        return len(self.points) or 1

    def point(self, i: int) -> Config:
        """The plain study of point ``i``."""
        return self.points[i] if self.points else self

    def noise_sigma(self) -> np.ndarray:
        """The noise standard deviation (units of y) at each SNR of a plain study.

        The one definition of the study's noise level, used for its records and its bound:
        ``sigma^2 = mean(y^2) / 10^(SNR / 10)`` over the record's samples, or over the first
        ``snr_samples`` samples when set.

        Returns
        -------
        ndarray, shape (snr, *channel_shape)
        """
        return self.signal.noise_sigma(np.array(self.sweep.snr_db), self.snr_samples)

    def point_values(self, i: int) -> dict[str, float | int]:
        """The swept fields' values at point ``i``, by field name."""
        values = itertools.product(*(a.values for a in self.axes)) if self.axes else [()]
        combo = next(itertools.islice(values, i, None))
        return {a.field: v for a, v in zip(self.axes, combo, strict=True)}

    def to_dict(self) -> dict[str, Any]:
        """The resolved config as plain data: a config document (TOML/JSON-able).

        :func:`parse_config` reads it back into this study.
        """
        d = {"name": self.name}
        sig = self.signal
        d["signal"] = {"samples": sig.samples, "dt": sig.dt, "frequency_unit": sig.frequency_unit}
        # MIMO fields appear only in MIMO studies, so a SISO study's hash never changes
        if sig.is_ambient:  # the family's fields only in its studies: no impulse hash moves
            d["signal"].update(excitation=sig.excitation, outputs=sig.outputs, inputs=sig.inputs)
            if sig.intensity is not None:
                d["signal"]["intensity"] = list(sig.intensity)
        elif sig.is_mimo:
            d["signal"].update(outputs=sig.outputs, inputs=sig.inputs)
        d["signal"]["modes"] = [{k: (list(v) if isinstance(v, tuple) else v)
                                 for k, v in dataclasses.asdict(m).items() if v is not None}
                                for m in sig.modes]
        sw = self.sweep
        d["sweep"] = {"columns": ({"fractions": list(sw.fractions)} if sw.fractions
                                  else list(sw.columns)),
                      "snr_db": list(sw.snr_db), "realisations": sw.realisations,
                      "seed": sw.seed}
        if self.axes:
            d["sweep"]["axes"] = {a.field: list(a.values) for a in self.axes}
        if self.noise != WHITE:
            d["noise"] = {"kind": self.noise.kind, "phi": self.noise.phi}
        # only when set, so that a study without it keeps its hash
        if self.snr_samples is not None:
            d.setdefault("noise", {})["snr_samples"] = self.snr_samples
        est = self.estimate
        d["estimate"] = {"methods": list(est.methods), "order": est.order,
                         "algorithm": est.algorithm, "reference": est.reference,
                         "pairing": est.pairing}
        if est.plugins:
            d["estimate"]["plugins"] = dict(est.plugins)
        if est.references is not None:  # 1-based, as the config gives them
            d["estimate"]["references"] = [r + 1 for r in est.references]
        if est.lags is not None:
            d["estimate"]["lags"] = est.lags
        d["run"] = {"jobs": self.run.jobs, "chunk": self.run.chunk}
        return d

    def identities(self) -> list[dict]:
        """Identities of the external estimators (what keys their stored work)."""
        return [m.identity() for m in self.estimate.external]

    def study_hash(self) -> str:
        """Hash of everything that determines the results.

        That is the config without ``[run]``, the external estimators' identities, the storage
        format version and the kernel version.
        """
        d = self.to_dict()
        del d["run"]
        if self.estimate.external:
            d["estimate"]["identities"] = self.identities()
        d["format_version"] = FORMAT_VERSION
        d["kernel_version"] = KERNEL_VERSION
        blob = json.dumps(d, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


# --------------------------------------------------------------------------- validation


def _unknown(table: dict, allowed: tuple[str, ...], prefix: str, source: str | None) -> None:
    for key in table:
        if key not in allowed:
            hint = difflib.get_close_matches(key, allowed, n=1)
            rule = f"unknown key; expected one of {', '.join(allowed)}"
            if hint:
                rule += f" (did you mean {hint[0]!r}?)"
            raise ConfigError(prefix + key, table[key], rule, source)


def _table(doc: dict, key: str, source: str | None, required: bool = True) -> dict:
    if key not in doc:
        if required:
            raise ConfigError(key, None, "missing table", source)
        return {}
    if not isinstance(doc[key], dict):
        raise ConfigError(key, doc[key], "must be a table", source)
    return doc[key]


def _int(v: Any, field: str, source: str | None, lo: int | None = None) -> int:
    problem = integer_problem(v, lo)  # the rule the API's and the command's counts follow
    if problem is not None:
        raise ConfigError(field, v, problem, source)
    return int(v)


def _float(v: Any, field: str, source: str | None) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ConfigError(field, v, "must be a number", source)
    if not math.isfinite(v):
        raise ConfigError(field, v, "must be finite", source)
    return float(v)


def _required(table: dict, key: str, prefix: str, source: str | None) -> Any:
    if key not in table:
        raise ConfigError(prefix + key, None, "missing", source)
    return table[key]


def _no_duplicates(values: tuple, field: str, source: str | None) -> None:
    seen = set()
    for v in values:
        if v in seen:
            raise ConfigError(field, list(values), f"duplicate value {v!r}", source)
        seen.add(v)


def _vector(v: Any, length: int, field: str, source: str | None) -> tuple[float, ...]:
    if not isinstance(v, list) or len(v) != length:
        raise ConfigError(field, v, f"must be a list of {length} numbers", source)
    out = tuple(_float(x, f"{field}[{i}]", source) for i, x in enumerate(v))
    if not any(out):
        raise ConfigError(field, v, "must not be all zero", source)
    return out


def _modes(raw: Any, unit: str, dt: float, source: str | None,
           outputs: int = 1, inputs: int = 1, ambient: bool = False) -> tuple[Mode, ...]:
    if not isinstance(raw, list) or not raw:
        raise ConfigError("signal.modes", raw, "must be a non-empty list of tables", source)
    nyquist = math.pi / dt if unit == "rad/s" else 0.5 / dt
    modes = []
    for i, m in enumerate(raw):
        p = f"signal.modes.{i + 1}."  # modes count from 1, as in the sweep keys modes.K.*
        if not isinstance(m, dict):
            raise ConfigError(p[:-1], m, "must be a table {amplitude, frequency, damping}", source)
        mimo = outputs * inputs > 1
        if ambient:  # the level follows from the forces: no amplitude
            keys = ("frequency", "damping", "shape", "participation")
        else:
            keys = ("amplitude", "frequency", "damping") + (("shape", "participation") if mimo
                                                            else ())
        if ambient and "amplitude" in m:
            raise ConfigError(p + "amplitude", m["amplitude"], 'applies to excitation = '
                              '"impulse" only (an ambient mode\'s level follows from '
                              'signal.intensity, its participation and its shape)', source)
        _unknown(m, keys, p, source)
        a = None if ambient else _float(_required(m, "amplitude", p, source), p + "amplitude",
                                        source)
        f = _float(_required(m, "frequency", p, source), p + "frequency", source)
        z = _float(_required(m, "damping", p, source), p + "damping", source)
        if a == 0:
            raise ConfigError(p + "amplitude", a, "must be non-zero", source)
        if not 0 < f < nyquist:
            raise ConfigError(
                p + "frequency", f, f"must be in (0, Nyquist = {nyquist:g} {unit}) for dt={dt:g}",
                source,
            )
        if not 0 <= z < 1:
            raise ConfigError(p + "damping", z, "must satisfy 0 <= damping < 1", source)
        if ambient and z == 0:
            raise ConfigError(p + "damping", z, 'must be > 0 for excitation = "ambient" (an '
                              "undamped mode has no stationary response)", source)
        shape = part = None
        if ambient:  # optional: ones by default
            if "shape" in m:
                shape = _vector(m["shape"], outputs, p + "shape", source)
            if "participation" in m:
                part = _vector(m["participation"], inputs, p + "participation", source)
        elif mimo:
            shape = _vector(_required(m, "shape", p, source), outputs, p + "shape", source)
            part = _vector(_required(m, "participation", p, source), inputs,
                           p + "participation", source)
        modes.append(Mode(a, f, z, shape, part))
    return tuple(modes)


def _ambient_rule(samples: int, estimate: Estimate, outputs: int):
    """Why a column count does not suit an ambient study (``None`` if it does).

    The lags ``L`` (``estimate.lag_count(c)``) must leave a sample, ``L <= N - 1``, and suit the
    correlation Hankel matrix of the built-in methods
    (:func:`bench.kernels.ambient.check_lag_columns`), SSI-dat's data Hankel matrix
    (:func:`bench.kernels.ambient.check_ssi_dat`) and the output-only peers' block matrices
    (:func:`bench.peers.check_ambient`). The counts that pass form an interval.
    """
    from .kernels.ambient import check_lag_columns, check_ssi_dat
    from .peers import check_ambient

    refs = outputs if estimate.references is None else len(estimate.references)
    built = tuple(m for m in estimate.methods if m in AMBIENT)
    peers = tuple(m.name for m in estimate.external if m.kind == "peer")
    how = "estimate.lags" if estimate.lags is not None else "2 c + 1 (the default lags)"

    def rule(c: int) -> str | None:
        lags = estimate.lag_count(c)
        if lags > samples - 1:
            return (f"needs lags = {how} = {lags} <= samples - 1 = {samples - 1}: a shorter "
                    "column count or lags, or a longer record")
        try:
            if built:
                check_lag_columns(lags, c, estimate.order, outputs, refs, built)
            if "ssi-dat" in built:
                check_ssi_dat(samples, lags, c, estimate.order, outputs, refs)
            for name in peers:  # their block matrices' own needs (bench.peers)
                check_ambient(name, samples, outputs, c, estimate.order, lags,
                              estimate.references)
        except ValueError as exc:
            text = str(exc)
            return text.split(": ", 1)[1] if text.startswith(f"columns = {c}: ") else text
        return None

    return rule


def _columns(raw: Any, samples: int, order: int, outputs: int, inputs: int,
             methods: tuple[str, ...], source: str | None,
             rule=None) -> tuple[tuple[int, ...], tuple[float, ...] | None]:
    """The column counts (and fractions, if given so), each checked before any is listed.

    The check is against :func:`column_range` (of the study's methods), or ``rule(c)`` (a
    message where ``c`` does not suit the study, ``None`` where it does) when given; the valid
    counts form an interval either way, so a range is checked at its ends.
    """
    field = "sweep.columns"
    lo, hi = column_range(samples, order, outputs, inputs, methods)
    if rule is None:
        def rule(c: int) -> str | None:
            return None if lo <= c <= hi else column_rule(samples, c, order, outputs, inputs,
                                                          methods)

    def check(c: int, name: str) -> None:
        problem = rule(c)
        if problem is not None:
            raise ConfigError(name, c, problem, source)

    if isinstance(raw, dict) and "fractions" in raw:
        _unknown(raw, ("fractions",), field + ".", source)
        fr = raw["fractions"]
        if not isinstance(fr, list) or not fr:
            raise ConfigError(field + ".fractions", fr, "must be a non-empty list of numbers "
                              "in (0, 1)", source)
        fractions = tuple(_float(v, f"{field}.fractions[{i}]", source) for i, v in enumerate(fr))
        _no_duplicates(fractions, field + ".fractions", source)
        cols = []
        for i, f in enumerate(fractions):
            if not 0 < f < 1:
                raise ConfigError(f"{field}.fractions[{i}]", f, "must be in (0, 1)", source)
            c = round(f * samples)
            problem = rule(c)
            if problem is not None:
                raise ConfigError(f"{field}.fractions[{i}]", f, f"gives c = round({f:g} x "
                                  f"{samples}) = {c}, which " + problem, source)
            cols.append(c)
        if len(set(cols)) < len(cols):
            raise ConfigError(field + ".fractions", list(fractions), f"give the column counts "
                              f"{cols} for samples={samples}: two fractions round to the same "
                              "count", source)
        return tuple(cols), fractions
    if isinstance(raw, dict):
        _unknown(raw, ("start", "stop", "step"), field + ".", source)
        start = _int(_required(raw, "start", field + ".", source), field + ".start", source, 1)
        stop = _int(_required(raw, "stop", field + ".", source), field + ".stop", source, 1)
        step = _int(raw.get("step", 1), field + ".step", source, 1)
        if stop < start:
            raise ConfigError(field + ".stop", stop, f"must be >= start = {start}", source)
        check(start, field + ".start")
        last = start + (stop - start) // step * step  # arithmetic: nothing is listed yet
        check(last, field + ".stop" if last == stop else field)
        return tuple(range(start, stop + 1, step)), None
    if isinstance(raw, list) and raw:
        cols = tuple(_int(v, f"{field}[{i}]", source, 1) for i, v in enumerate(raw))
        _no_duplicates(cols, field, source)
        for c in cols:
            check(c, field)
        return cols, None
    raise ConfigError(field, raw, "must be {start, stop, step}, {fractions} or a non-empty "
                      "list", source)


def _check_power(signal: SignalModel, source: str | None,
                 reference: int | None = None) -> None:
    """The SNR is relative to the noise-free signal's mean square: it must be a normal float.

    That of the record, or of its first ``reference`` samples (``[noise] snr_samples``).
    """
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        power = signal.mean_square(reference)
    bad = ~((power >= np.finfo(float).tiny) & (power < np.inf))
    if np.any(bad):
        where = "" if np.ndim(power) == 0 else f" in channel {tuple(int(i) for i in np.argwhere(bad)[0])}"
        value = float(np.ravel(power)[np.flatnonzero(np.ravel(bad))[0]])
        if reference is not None:
            raise ConfigError(
                "noise.snr_samples", reference,
                f"the noise-free signal's mean square over its first {reference} samples"
                f"{where} is {value!r}; it must be a positive, finite, normal number (the SNR "
                "is defined relative to it; sample 0 of every mode is 0)", source)
        raise ConfigError(
            "signal", value,
            f"the noise-free signal's mean square{where} must be a positive, finite, normal "
            f"number (the SNR is defined relative to it); check signal.dt = {signal.dt!r} and "
            "the modes' amplitude and frequency (a phase advance or amplitude that under- or "
            "overflows)", source)


def _name(doc: dict, source: str | None) -> str:
    name = _required(doc, "name", "", source)
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}", name):
        raise ConfigError("name", name, "must be 1 to 100 letters, digits, '.', '_' or '-' (it "
                          "names the default run directory)", source)
    return name


def _signal(doc: dict, source: str | None) -> SignalModel:
    sig = _table(doc, "signal", source)
    _unknown(sig, ("samples", "dt", "frequency_unit", "modes", "outputs", "inputs", "excitation",
                   "intensity"), "signal.", source)
    excitation = sig.get("excitation", EXCITATIONS[0])
    if not isinstance(excitation, str) or excitation not in EXCITATIONS:
        raise ConfigError("signal.excitation", excitation, "must be one of "
                          f"{', '.join(map(repr, EXCITATIONS))} (a free decay, or the stationary "
                          "response to white forces)", source)
    ambient = excitation == "ambient"
    if not ambient and "intensity" in sig:
        raise ConfigError("signal.intensity", sig["intensity"], 'applies to excitation = '
                          '"ambient" only', source)
    outputs = _int(sig.get("outputs", 1), "signal.outputs", source, 1)
    inputs = _int(sig.get("inputs", 1), "signal.inputs", source, 1)
    samples = _int(_required(sig, "samples", "signal.", source), "signal.samples", source, 4)
    dt = _float(_required(sig, "dt", "signal.", source), "signal.dt", source)
    if dt <= 0:
        raise ConfigError("signal.dt", dt, "must be > 0 (seconds)", source)
    unit = sig.get("frequency_unit", "rad/s")
    if unit not in FREQUENCY_UNITS:
        raise ConfigError("signal.frequency_unit", unit, 'must be "rad/s" or "Hz"', source)
    modes = _modes(_required(sig, "modes", "signal.", source), unit, dt, source, outputs, inputs,
                   ambient)
    if not ambient:
        return SignalModel(modes, dt, samples, unit, outputs, inputs)
    intensity = None
    if "intensity" in sig:
        raw = sig["intensity"]
        raw = [raw] if isinstance(raw, int | float) and not isinstance(raw, bool) else raw
        intensity = _vector(raw, inputs, "signal.intensity", source)
        for j, w in enumerate(intensity):
            if w < 0:
                raise ConfigError(f"signal.intensity[{j}]", w, "must be >= 0 (a force's "
                                  "two-sided power spectral density)", source)
    level = intensity or (1.0,) * inputs
    for i, m in enumerate(modes):
        part = m.participation or (1.0,) * inputs
        if not any(g != 0 and w > 0 for g, w in zip(part, level, strict=True)):
            raise ConfigError(f"signal.modes.{i + 1}.participation", list(part), "the mode is "
                              "excited by no force of non-zero signal.intensity (it would have no "
                              "response)", source)
    return SignalModel(modes, dt, samples, unit, outputs, inputs, excitation, intensity)


def _snr(raw: Any, source: str | None) -> tuple[float, ...]:
    if isinstance(raw, int | float) and not isinstance(raw, bool):
        raw = [raw]
    if not isinstance(raw, list) or not raw:
        raise ConfigError("sweep.snr_db", raw, "must be a non-empty list of numbers", source)
    snr = tuple(_float(v, f"sweep.snr_db[{i}]", source) for i, v in enumerate(raw))
    for i, v in enumerate(snr):
        if not -100.0 <= v <= 200.0:
            raise ConfigError(f"sweep.snr_db[{i}]", v, "must be within -100 .. 200 dB", source)
    _no_duplicates(snr, "sweep.snr_db", source)
    return snr


def _plugins(est: dict, source: str | None) -> dict[str, str]:
    raw = est.get("plugins", {})
    if not isinstance(raw, dict):
        raise ConfigError("estimate.plugins", raw, "must be a table of name = "
                          "\"module:function\" or \"file.py:function\"", source)
    for name, spec in raw.items():
        field = f"estimate.plugins.{name}"
        if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_.-]*", name):
            raise ConfigError(field, spec, "the name must be letters, digits, '.', '_' or '-'",
                              source)
        if name in BUILTINS:
            raise ConfigError(field, spec, f"{name!r} is a built-in estimator; give the "
                              "plugin another name", source)
        if not isinstance(spec, str):
            raise ConfigError(field, spec, "must be a string \"module:function\" or "
                              "\"file.py:function\"", source)
    return dict(raw)


def _estimate(doc: dict, signal: SignalModel, source: str | None) -> Estimate:
    est = _table(doc, "estimate", source, required=False)
    _unknown(est, ("methods", "order", "algorithm", "reference", "plugins", "pairing",
                   "references", "lags"), "estimate.", source)
    plugins = _plugins(est, source)
    ambient = signal.is_ambient
    for key in ("references", "lags"):
        if key in est and not ambient:
            raise ConfigError(f"estimate.{key}", est[key], 'applies to signal.excitation = '
                              '"ambient" only', source)
    methods_raw = est.get("methods", ["next-era", "next-mstd"] if ambient else ["era", "mstd"])
    if not isinstance(methods_raw, list) or not methods_raw:
        raise ConfigError("estimate.methods", methods_raw, "must be a non-empty list", source)
    base = Path(source).resolve().parent if source else Path.cwd()
    resolved = []
    for i, m in enumerate(methods_raw):
        if not isinstance(m, str):
            raise ConfigError(f"estimate.methods[{i}]", m, "must be a method name", source)
        try:
            resolved.append(resolve(m, plugins, base))
        except MethodError as exc:
            raise ConfigError(f"estimate.methods[{i}]", m, str(exc), source) from None
    methods = tuple(methods_raw)
    _no_duplicates(methods, "estimate.methods", source)
    order = _int(est.get("order", 2 * len(signal.modes)), "estimate.order", source, 2)
    if order % 2:
        raise ConfigError("estimate.order", order, "must be even (complex-conjugate pairs)", source)
    fallback = "next-mstd" if ambient else "mstd"
    reference = est.get("reference", fallback if fallback in methods else methods[0])
    if reference not in methods:
        raise ConfigError("estimate.reference", reference,
                          f"must be one of estimate.methods ({', '.join(methods)})", source)
    algorithm = est.get("algorithm", "fast")
    if algorithm not in ALGORITHMS:
        raise ConfigError("estimate.algorithm", algorithm,
                          f"must be one of {', '.join(ALGORITHMS)}", source)
    pairing = est.get("pairing", PAIRINGS[0])
    if not isinstance(pairing, str) or pairing not in PAIRINGS:
        raise ConfigError("estimate.pairing", pairing,
                          f"must be one of {', '.join(PAIRINGS)} (gated: a pole counts for a "
                          "mode only within its resolution gate)", source)
    for i, m in enumerate(resolved):
        if signal.excitation not in m.excitations:
            kinds = " and ".join(m.excitations)
            ours = ", ".join(n for n in BUILTINS if builtin(n).excitations == (signal.excitation,))
            raise ConfigError(f"estimate.methods[{i}]", m.name, f"takes {kinds} records, not "
                              f"signal.excitation = {signal.excitation!r} (the built-in "
                              f"{signal.excitation} estimators are {ours}; a plugin declares "
                              "estimate.excitation)", source)
    if ambient and algorithm not in ("fast", "svd"):
        raise ConfigError("estimate.algorithm", algorithm, 'must be "fast" or "svd" for '
                          "ambient records (the correlation and subspace kernels have no "
                          "per-record loop)", source)
    references = lags = None
    if ambient:
        if "references" in est:
            raw = est["references"]
            if not isinstance(raw, list) or not raw:
                raise ConfigError("estimate.references", raw, "must be a non-empty list of "
                                  f"output numbers 1 .. {signal.outputs}", source)
            refs = tuple(_int(v, f"estimate.references[{i}]", source, 1)
                         for i, v in enumerate(raw))
            _no_duplicates(refs, "estimate.references", source)
            for i, r in enumerate(refs):
                if r > signal.outputs:
                    raise ConfigError(f"estimate.references[{i}]", r, "must be an output "
                                      f"number in 1 .. {signal.outputs} (outputs count from 1)",
                                      source)
            references = tuple(r - 1 for r in refs)
        if "lags" in est:
            lags = _int(est["lags"], "estimate.lags", source, 2)
            if lags > signal.samples - 1:
                raise ConfigError("estimate.lags", lags, "must be at most samples - 1 = "
                                  f"{signal.samples - 1}", source)
    if signal.is_mimo and not ambient:
        for i, m in enumerate(resolved):
            if not m.mimo:
                raise ConfigError(f"estimate.methods[{i}]", m.name,
                                  "has no MIMO form (MIMO studies support era, mstd and "
                                  "estimators that declare estimate.mimo = True)", source)
    used = {m.name for m in resolved}
    # file paths made absolute: the resolved config must mean the same from any directory
    specs = tuple((m.name, m.target if m.kind == "plugin" and m.target.startswith("/")
                   else plugins[m.name]) for m in resolved if m.name in plugins and m.name in used)
    return Estimate(methods, order, algorithm, reference, specs,
                    tuple(m for m in resolved if not m.builtin), pairing, references, lags)


def _sweep(doc: dict, signal: SignalModel, estimate: Estimate, source: str | None) -> Sweep:
    sw = _table(doc, "sweep", source)
    _unknown(sw, ("columns", "snr_db", "realisations", "seed", "axes"), "sweep.", source)
    rule = _ambient_rule(signal.samples, estimate, signal.outputs) if signal.is_ambient else None
    columns, fractions = _columns(_required(sw, "columns", "sweep.", source), signal.samples,
                                  estimate.order, signal.outputs, signal.inputs,
                                  estimate.methods, source, rule)
    snr = _snr(_required(sw, "snr_db", "sweep.", source), source)
    reals = _int(_required(sw, "realisations", "sweep.", source), "sweep.realisations", source, 1)
    seed = _int(_required(sw, "seed", "sweep.", source), "sweep.seed", source, 0)
    return Sweep(columns, snr, reals, seed, fractions)


_MODE_AXIS = re.compile(r"modes\.([1-9][0-9]*)\.(amplitude|frequency|damping)")


def _axes(doc: dict, source: str | None) -> tuple[Axis, ...]:
    """``[sweep.axes]``: known fields, non-empty lists of distinct values.

    The values' own rules are checked point by point, by the same code as the fields'.
    """
    sw = doc.get("sweep")
    raw = sw.get("axes", {}) if isinstance(sw, dict) else {}
    if not isinstance(raw, dict):
        raise ConfigError("sweep.axes", raw, "must be a table of field = [values]", source)
    modes = doc.get("signal", {}).get("modes") if isinstance(doc.get("signal"), dict) else None
    n_modes = len(modes) if isinstance(modes, list) else 0
    axes, count = [], 1
    for field, values in raw.items():
        name = f"sweep.axes.{field}"
        m = _MODE_AXIS.fullmatch(field)
        if field not in AXES and not m:
            hint = difflib.get_close_matches(field, AXES + ("modes.1.frequency",), n=1)
            raise ConfigError(name, values, "not a field that can be swept; expected "
                              f"{', '.join(AXES)} or modes.K.amplitude|frequency|damping (K "
                              "counts modes from 1)"
                              + (f" (did you mean {hint[0]!r}?)" if hint else ""), source)
        if m and int(m.group(1)) > n_modes:
            raise ConfigError(name, values, f"signal.modes has {n_modes} mode(s); mode numbers "
                              "count from 1", source)
        if not isinstance(values, list) or not values:
            raise ConfigError(name, values, "must be a non-empty list of values", source)
        for i, v in enumerate(values):
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ConfigError(f"{name}[{i}]", v, "must be a number", source)
        _no_duplicates(tuple(values), name, source)
        count *= len(values)
        if count > MAX_POINTS:
            raise ConfigError("sweep.axes", {a.field: len(a.values) for a in axes} | {
                field: len(values)}, f"more than {MAX_POINTS:,} combinations", source)
        axes.append(Axis(field, tuple(values)))
    return tuple(axes)


def _substitute(doc: dict, axes: tuple[Axis, ...], combo: tuple) -> dict:
    """A copy of ``doc`` without ``[sweep.axes]``, with each swept field set to its value."""
    out = copy.deepcopy(doc)
    del out["sweep"]["axes"]
    for axis, value in zip(axes, combo, strict=True):
        m = _MODE_AXIS.fullmatch(axis.field)
        if m:
            mode = out["signal"]["modes"][int(m.group(1)) - 1]
            if isinstance(mode, dict):
                mode[m.group(2)] = value
        elif axis.field == "order":
            out.setdefault("estimate", {})["order"] = value
        elif axis.field.startswith("noise."):
            out.setdefault("noise", {})[axis.field.split(".", 1)[1]] = value
        else:
            out.setdefault("signal", {})[axis.field] = value
    return out


def _noise(doc: dict, source: str | None) -> NoiseModel:
    raw = _table(doc, "noise", source, required=False)
    _unknown(raw, ("kind", "phi", "snr_samples"), "noise.", source)
    kind = raw.get("kind", "white")
    if kind not in KINDS:
        raise ConfigError("noise.kind", kind, f"must be one of {', '.join(KINDS)}", source)
    if kind == "white" and "phi" in raw:
        raise ConfigError("noise.phi", raw["phi"], 'applies to kind = "ar1" only', source)
    if kind == "ar1" and "phi" not in raw:
        raise ConfigError("noise.phi", None, 'missing: kind = "ar1" needs phi, |phi| < 1',
                          source)
    phi = _float(raw.get("phi", 0.0), "noise.phi", source)
    try:
        return NoiseModel(kind, phi)
    except NoiseModelError as exc:
        raise ConfigError(f"noise.{exc.field}", exc.value, exc.rule, source) from None


def _snr_samples(doc: dict, signal: SignalModel, source: str | None) -> int | None:
    """``[noise] snr_samples``: an integer reference length within the absolute size limit.

    The study-wide rules (at most the longest record, a normal mean square at every point)
    are :func:`_check_reference`'s, once every point is valid.
    """
    raw = doc.get("noise", {})
    if "snr_samples" not in raw:
        return None
    field = "noise.snr_samples"
    m = _int(raw["snr_samples"], field, source, 2)
    ch = signal.outputs * signal.inputs
    if m * ch > MAX_REFERENCE:
        raise ConfigError(field, m, f"must be at most {MAX_REFERENCE // ch:,} samples (the "
                          f"longest record of {ch} channel(s) a study may hold)", source)
    return m


def _check_reference(points: list[Config], where: list[str], source: str | None) -> None:
    """``snr_samples`` against the study: at most its longest record, and a normal mean square.

    The reference's mean square is evaluated for every point and every work unit, so it is
    never longer than the study's records; ``where`` names each point's combination of
    ``[sweep.axes]`` ("" for a plain study).
    """
    m = points[0].snr_samples
    if m is None:
        return
    longest = max(p.signal.samples for p in points)
    if m > longest:
        raise ConfigError("noise.snr_samples", m, f"must be at most the study's longest "
                          f"record, N = {longest} (the SNR is the mean power over the first "
                          "snr_samples samples of a record)", source)
    for point, at in zip(points, where, strict=True):
        try:
            _check_power(point.signal, source, m)
        except ConfigError as exc:
            raise ConfigError(exc.field, exc.value, exc.rule + at, source) from None


def _run(doc: dict, source: str | None) -> RunSettings:
    run = _table(doc, "run", source, required=False)
    _unknown(run, ("jobs", "chunk"), "run.", source)
    jobs = _int(run.get("jobs", 2), "run.jobs", source, 1)
    chunk = _int(run.get("chunk", DEFAULT_CHUNK), "run.chunk", source, 1)
    return RunSettings(jobs, chunk)


def _check_size(signal: SignalModel, sweep: Sweep, estimate: Estimate, run: RunSettings,
                source: str | None) -> None:
    """Sizes that no machine could hold, refused by arithmetic before anything is allocated."""
    ch = signal.channels
    # one realisation's records at every SNR, with their noise: the smallest possible unit
    record = 16 * len(sweep.snr_db) * signal.samples * ch
    if signal.is_ambient:  # and its state draws and states (2 m per sample each)
        record += 16 * signal.samples * 2 * len(signal.modes)
    if record > MAX_RECORD_BYTES:
        raise ConfigError(
            "signal.samples", signal.samples,
            f"one realisation's records ({len(sweep.snr_db)} SNRs x {ch} channel(s)) would need "
            f"{record / 2**30:.1f} GiB of memory (limit {MAX_RECORD_BYTES / 2**30:.0f} GiB)",
            source)
    # every per-realisation estimate is kept in memory (damping and frequency, 8 bytes each)
    need = (16 * sweep.realisations * len(sweep.columns) * len(sweep.snr_db)
            * len(estimate.methods) * len(signal.modes))
    if need > MAX_RESULT_BYTES:
        raise ConfigError(
            "sweep.realisations", sweep.realisations,
            f"the per-realisation results would need {need / 2**30:.1f} GiB of memory (limit "
            f"{MAX_RESULT_BYTES / 2**30:.0f} GiB): use fewer realisations or a smaller grid, "
            "or split the study by seed", source)
    units = len(sweep.columns) * -(-sweep.realisations // run.chunk)
    if units > MAX_UNITS:
        raise ConfigError(
            "run.chunk", run.chunk, f"gives {units:,} work units ({len(sweep.columns)} column "
            f"counts x {sweep.realisations:,} realisations in chunks of {run.chunk}); at most "
            f"{MAX_UNITS:,}: use a larger run.chunk", source)


def _parse_plain(doc: dict, source: str | None) -> Config:
    name = _name(doc, source)
    signal = _signal(doc, source)
    estimate = _estimate(doc, signal, source)
    sweep = _sweep(doc, signal, estimate, source)
    run = _run(doc, source)
    noise = _noise(doc, source)
    snr_samples = _snr_samples(doc, signal, source)
    if signal.is_ambient:
        if noise != WHITE:
            raise ConfigError("noise.kind", noise.kind, 'must be "white" for signal.excitation = '
                              '"ambient" (white measurement noise on the stationary response)',
                              source)
        if snr_samples is not None:
            raise ConfigError("noise.snr_samples", snr_samples, "applies to impulse records "
                              "only (an ambient record's SNR is per channel, relative to the "
                              "stationary variance, the same at every length)", source)
    _check_size(signal, sweep, estimate, run, source)
    _check_power(signal, source)  # after the size rules: it evaluates the whole record
    return Config(name=name, signal=signal, sweep=sweep, estimate=estimate, run=run,
                  noise=noise, snr_samples=snr_samples)


def parse_config(doc: dict, source: str | None = None) -> Config:
    """Validate a config document (as read from TOML) and build a :class:`Config`.

    Sections are checked in dependency order (the signal, then the estimate, whose order the
    column counts depend on, then the sweep and the run), and sizes by arithmetic before the
    signal is evaluated, so that validation itself never allocates per column or per sample.
    A study with ``[sweep.axes]`` is validated point by point, by the same rules; a combination
    that is impossible is refused naming it.

    Raises
    ------
    ConfigError
        On the first bad field, naming it, its value and the rule.
    """
    if not isinstance(doc, dict):
        raise ConfigError("<document>", doc, "must be a table", source)
    _unknown(doc, ("name", "signal", "noise", "sweep", "estimate", "run"), "", source)
    axes = _axes(doc, source)
    if not axes:
        if isinstance(doc.get("sweep"), dict) and "axes" in doc["sweep"]:
            doc = {**doc, "sweep": {k: v for k, v in doc["sweep"].items() if k != "axes"}}
        config = _parse_plain(doc, source)
        _check_reference([config], [""], source)
        return config
    points, where = [], []
    for combo in itertools.product(*(a.values for a in axes)):
        at = ", ".join(f"{a.field}={v!r}" for a, v in zip(axes, combo, strict=True))
        where.append(f" (at the combination {at} of sweep.axes)")
        try:
            points.append(_parse_plain(_substitute(doc, axes, combo), source))
        except ConfigError as exc:
            raise ConfigError(exc.field, exc.value, exc.rule + where[-1], source) from None
    _check_reference(points, where, source)
    first = points[0]
    need = 16 * len(points) * first.sweep.realisations * len(first.sweep.columns) * len(
        first.sweep.snr_db) * len(first.estimate.methods) * len(first.signal.modes)
    if need > MAX_RESULT_BYTES:
        raise ConfigError("sweep.axes", {a.field: len(a.values) for a in axes},
                          f"{len(points)} points' per-realisation results would need "
                          f"{need / 2**30:.1f} GiB of memory (limit "
                          f"{MAX_RESULT_BYTES / 2**30:.0f} GiB)", source)
    return dataclasses.replace(first, axes=axes, points=tuple(points))


def load_config(path: str | Path, overrides: dict[str, Any] | None = None) -> Config:
    """Read and validate a TOML config, applying dotted-key ``overrides`` first.

    Parameters
    ----------
    path : str or Path
    overrides : dict, optional
        ``{"sweep.realisations": 10, ...}``; ``None`` values are ignored.

    Raises
    ------
    ConfigError
        For an unreadable file, a TOML syntax error or any bad field.
    """
    path = Path(path)
    source = str(path)
    try:
        text = read_bounded(path, CONFIG_LIMIT).decode("utf-8-sig")  # a BOM is not content
    except ReadError as exc:
        raise ConfigError("<file>", source, exc.reason) from None
    except UnicodeDecodeError as exc:
        raise ConfigError("<file>", source, f"is not UTF-8 text ({exc.reason} at byte "
                          f"{exc.start})") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("<file>", source, f"is not valid TOML ({exc})") from None
    for key, value in (overrides or {}).items():
        if value is None:
            continue
        table, _, leaf = key.rpartition(".")
        target = doc.setdefault(table, {}) if table else doc
        if not isinstance(target, dict):
            raise ConfigError(table, target, "must be a table", source)
        target[leaf] = value
    return parse_config(doc, source)
