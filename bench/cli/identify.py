"""``identify``: the modes of a measured record (:func:`bench.identify`), as a table, CSV or JSON.

The command parses its options, reads the record (:func:`bench.datafile.read_record`), calls
:func:`bench.identify` and reports; the result renders itself
(:meth:`bench.api.Identification.to_dict`, ``to_frame``, ``to_text``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ..errors import UserError
from ..methods import AMBIENT, BUILTIN, BUILTIN_MIMO, EXCITATIONS
from .base import choices, command, warn
from .progress import IdentifyProgress


def _identify_orders(text: str | None) -> tuple[int, ...] | None:
    """``--orders``: ``START:STOP:STEP`` (STOP included; STEP default 2) or a comma list."""
    if text is None:
        return None
    import re

    shown = repr(text if len(text) <= 60 else text[:60] + "...")
    m = re.fullmatch(r"\s*(\d+)\s*:\s*(\d+)\s*(?::\s*(\d+)\s*)?", text)
    try:
        if m:
            lo, hi, step = int(m.group(1)), int(m.group(2)), int(m.group(3) or 2)
            if step < 1:
                raise ValueError
            orders = range(lo, hi + 1, step)  # checked by arithmetic, never listed first
        else:
            orders = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise UserError(f"--orders {shown}: expected START:STOP:STEP (e.g. 2:40:2, STOP "
                        "included) or a comma-separated list of even orders") from None
    from ..api import check_orders

    try:
        return check_orders(orders)
    except ValueError as exc:
        raise UserError(f"--orders {shown}: {exc.reason}") from None


#: ``bench.identify``'s arguments that are ``identify``'s options of the same name.
_IDENTIFY_OPTIONS = ("order", "orders", "columns", "tol_frequency", "tol_damping", "min_mac",
                     "min_stable", "uncertainty", "confidence", "lags", "observer", "markov",
                     "excitation", "method")
#: ``bench.identify``'s arguments the command names otherwise, as the user typed them.
_IDENTIFY_RENAMED = {"inputs": "--input", "references": "--references"}


def _identify_message(exc: ValueError, data=None, typed: dict | None = None) -> str:
    """A :func:`bench.identify` refusal in the command's words: ``--order 3``, not ``order=3``.

    Its refusals of ``y`` are about the record file; ``typed`` holds the text of the options
    given as channel lists (``--input``, ``--references``), shown as typed.
    """
    name, shown = getattr(exc, "name", None), getattr(exc, "shown", None)
    if name in _IDENTIFY_OPTIONS and shown is not None:
        return f"--{name.replace('_', '-')} {shown}: {exc.reason}"
    if name in _IDENTIFY_RENAMED and getattr(exc, "reason", None) is not None:
        text = (typed or {}).get(name)
        return f"{_IDENTIFY_RENAMED[name]} {text!r}: {exc.reason}" if text is not None else \
            f"{_IDENTIFY_RENAMED[name]}: {exc.reason}"
    if data is not None and name == "y" and shown is None:
        return f"{data}: {exc.reason}"
    return str(exc)


def _identify_check(check, *args):
    """An option checked by :mod:`bench.api`'s own rule before the record is read."""
    try:
        return check(*args)
    except ValueError as exc:
        raise UserError(_identify_message(exc)) from None


def _identify_plot_path(plot: str | None) -> Path | None:
    """``--plot``: a file with a .png, .pdf or .svg suffix, not a directory."""
    if plot is None:
        return None
    path = Path(plot)
    if not plot.strip() or plot.endswith(("/", "\\")) or path.is_dir() \
            or path.suffix.lower() not in (".png", ".pdf", ".svg") or not path.stem:
        raise UserError(f"--plot {plot!r}: must name a .png, .pdf or .svg file (not a "
                        "directory)")
    if not path.parent.is_dir():
        raise UserError(f"--plot {plot!r}: directory {path.parent} does not exist")
    return path



_TimeUnit = choices("TimeUnit", ("s", "ms", "us"))
_Detrend = choices("Detrend", ("none", "mean", "linear"))
_IdentifyFormat = choices("IdentifyFormat", ("table", "csv", "json"))
_IdentifyMethod = choices("IdentifyMethod", (*BUILTIN, *AMBIENT))
_Excitation = choices("Excitation", EXCITATIONS)
_Markov = choices("Markov", ("okid", "fir"))


def _channel_list(option: str, text: str | None, names) -> list[str] | None:
    """``--input`` / ``--references``: channel names or 1-based numbers, comma-separated."""
    if text is None:
        return None
    out = []
    for token in (t.strip() for t in text.split(",")):
        if token in names:
            out.append(token)
        elif token.isdigit() and 1 <= int(token) <= len(names):
            out.append(names[int(token) - 1])
        else:
            what = f"channel number {token} is not in 1 .. {len(names)}" if token.isdigit() \
                else f"no channel is named {token!r}"
            raise UserError(f"{option} {text!r}: {what} (the channels: {', '.join(names)}; "
                            "a name or a 1-based number among them)")
    return out
_NoiseModel = choices("NoiseModel", ("ar", "white"))


@command
def identify(
    data: Annotated[Path, typer.Argument(
        metavar="DATA",
        help="The record: CSV/TSV/whitespace text (one column per channel, optional header, "
        "# comments, a key-value preamble), LabVIEW .lvm, .npy, .npz or MATLAB .mat.")],
    dt: Annotated[float | None, typer.Option(
        metavar="SECONDS",
        help="Sampling interval (s); checked against what the file states (a time column, "
        "Delta_X, a preamble's sample rate).", show_default=False)] = None,
    time_column: Annotated[str | None, typer.Option(
        metavar="COLUMN",
        help="Time column (1-based number or header name); gives --dt. A header name such as "
        "time, t, time_s or 't (ms)' is found without it.", show_default=False)] = None,
    time_unit: Annotated[_TimeUnit | None, typer.Option(
        metavar="s|ms|us", help="Unit of the time column (default: the header's, else s).",
        show_default=False)] = None,
    delimiter: Annotated[str, typer.Option(
        metavar="CHAR", help="Field separator of a text file: auto, one character, '\\t' (or tab), space.")
    ] = "auto",
    variable: Annotated[str | None, typer.Option(
        metavar="NAME", help="The array of a .npz or .mat file.", show_default=False)] = None,
    channels: Annotated[str | None, typer.Option(
        metavar="A,B",
        help="The channels, in this order (default: every column but the time): header names "
        "or column numbers and ranges, comma-separated, e.g. top,middle or 2,4-6 (1-based, the "
        "file's columns, the time column counted, as for --time-column).",
        show_default=False)] = None,
    segment: Annotated[int | None, typer.Option(
        metavar="K",
        min=1, help="The segment of a LabVIEW .lvm file (default: every segment, which must "
        "continue one another).", show_default=False)] = None,
    start: Annotated[str | None, typer.Option(
        metavar="SAMPLE|TIME",
        help="First sample kept: a sample number (500) or a time from the first sample (2.5s, "
        "300ms), whatever the time column's first value.",
        show_default=False)] = None,
    stop: Annotated[str | None, typer.Option(
        metavar="SAMPLE|TIME", help="End of the span kept (excluded): a sample number or a time.",
        show_default=False)] = None,
    decimate: Annotated[int | None, typer.Option(
        metavar="K", min=1, help="Keep every K-th sample, after a zero-phase FIR anti-aliasing filter.",
        show_default=False)] = None,
    detrend: Annotated[_Detrend, typer.Option(
        metavar="none|mean|linear",
        help="Remove each channel's mean or least-squares line first.")] = _Detrend.none,
    order: Annotated[int | None, typer.Option(
        metavar="N", help="Model order: twice the number of modes (default: 4; with --orders, the lowest "
        "order of the diagram holding every physical mode).", show_default=False)] = None,
    orders: Annotated[str | None, typer.Option(
        metavar="START:STOP:STEP",
        help="Stabilisation diagram over these orders: START:STOP:STEP (STOP included), e.g. "
        "2:40:2, or a comma list.", show_default=False)] = None,
    columns: Annotated[int | None, typer.Option(
        metavar="C", help="Column count c of H1 (default: min(N // 2, max(800, 20 x the largest order), "
        "4000): half the record up to 1,600 samples, bounded beyond; at most 4000).",
        show_default=False)] = None,
    method: Annotated[_IdentifyMethod, typer.Option(
        metavar="METHOD",
        help=f"{' or '.join(BUILTIN_MIMO)} (joint over channels), or for one channel any other "
        f"built-in estimator ({', '.join(m for m in BUILTIN if m not in BUILTIN_MIMO)}).")
    ] = "mstd",
    per_channel: Annotated[bool, typer.Option(
        "--per-channel", help="Identify each channel on its own instead of jointly.")] = False,
    tol_frequency: Annotated[float, typer.Option(
        metavar="FRACTION",
        help="Stable: frequency within this fraction of the previous order's pole.")] = 0.01,
    tol_damping: Annotated[float, typer.Option(
        metavar="FRACTION",
        help="Stable: damping within this fraction of the previous order's pole.")] = 0.05,
    min_mac: Annotated[float, typer.Option(
        metavar="MAC", help="Stable (several channels): MAC with the previous order's shape at least this.")
    ] = 0.98,
    min_stable: Annotated[int | None, typer.Option(
        metavar="N", help="Orders a physical mode must be stable in (default: a third of the orders, at "
        "least 3).", show_default=False)] = None,
    uncertainty: Annotated[int, typer.Option(
        metavar="N", help="Parametric bootstrap records (e.g. 200): standard deviation, bias and interval of "
        "each mode, beside the Cramér-Rao bound.")] = 0,
    seed: Annotated[int, typer.Option(metavar="N", min=0, help="Seed of the bootstrap noise.")] = 0,
    confidence: Annotated[float, typer.Option(
        metavar="LEVEL",
        help="Level of the bootstrap interval.")] = 0.95,
    noise: Annotated[_NoiseModel, typer.Option(
        metavar="ar|white",
        help="Noise of the bootstrap records and the bound: ar (an AR model fitted to each "
        "channel's residual, order by BIC; white if no coefficient pays) or white.")
    ] = _NoiseModel.ar,
    fmt: Annotated[_IdentifyFormat, typer.Option(
        "--format", metavar="table|csv|json",
        help="table, csv or json.")] = "table",
    plot: Annotated[str | None, typer.Option(
        metavar="FILE",
        help="Write a figure (.png, .pdf or .svg): the stabilisation diagram with the leading "
        "singular values (with --orders), else the singular values.", show_default=False)
    ] = None,
    show: Annotated[int, typer.Option(metavar="N", min=0, help="Leading singular values printed.")] = 10,
    excitation: Annotated[_Excitation, typer.Option(
        metavar="impulse|ambient",
        help="impulse: a free decay or impulse response (with --input, a forced one); ambient: "
        "the response to unmeasured broadband forces, identified from its correlation "
        "functions (NExT with --method mstd or era, or ssi-cov, ssi-dat).")] = "impulse",
    references: Annotated[str | None, typer.Option(
        metavar="A,B",
        help="Ambient: reference channels of the correlations (names or 1-based numbers among "
        "the channels; default all).", show_default=False)] = None,
    lags: Annotated[int | None, typer.Option(
        metavar="L",
        help="Ambient: correlation lags (default 2 x columns + 1; columns default min(120, "
        "max(20, N // 30))). With --input: Markov parameters estimated (default min(N // 2, "
        "2c + 2), c = min(400, max(50, N // 10))).", show_default=False)] = None,
    input_: Annotated[list[str] | None, typer.Option(
        "--input", metavar="NAME",
        help="A measured input channel (force, base motion): name or 1-based number; repeat "
        "or comma-separate for several. The others are the outputs.", show_default=False)
    ] = None,
    markov: Annotated[_Markov, typer.Option(
        metavar="okid|fir",
        help="With --input: Markov parameters by OKID (any initial state) or least squares on "
        "the finite impulse response (from rest).")] = "okid",
    observer: Annotated[int | None, typer.Option(
        metavar="L", help="With --input and OKID: observer lags (default max(10, 2 ceil(n / p) "
        "+ 2)).", show_default=False)] = None,
) -> None:
    """Identify the modes of a measured free decay, impulse, ambient or forced response.

    Several channels (one column per sensor) are identified jointly by default: shared poles,
    a complex mode shape per mode (with its MPC) and the MAC between the modes. Prints
    frequency (Hz), damping ratio and energy (noise variances) of each mode, in ascending
    frequency, and the leading singular values of the Hankel matrix: a clear drop after the
    order-th supports the order. Ambient records (--excitation ambient) are identified from
    their correlation functions, forced ones (--input) from their Markov parameters.
    """
    import warnings

    from ..api import IdentifyWarning, check_confidence, check_order
    from ..api import identify as _identify
    from ..datafile import read_record

    method = _IdentifyMethod(method).value
    if order is not None:  # the options the record does not enter, before it is read
        _identify_check(check_order, order)
    _identify_check(check_confidence, confidence)
    diagram = _identify_orders(orders)
    plot_path = _identify_plot_path(plot)
    progress = IdentifyProgress()
    try:
        rec = read_record(data, dt=dt, time_column=time_column,
                          time_unit=time_unit.value if time_unit else None, delimiter=delimiter,
                          variable=variable, channels=channels, segment=segment,
                          start=start, stop=stop, decimate=decimate, progress=progress)
    finally:
        progress.close()
    names = rec.channels
    excitation = _Excitation(excitation).value
    typed = {"inputs": ",".join(input_) if input_ else None, "references": references}
    inputs = _channel_list("--input", typed["inputs"], names)
    refs = _channel_list("--references", references, names)
    if per_channel and (inputs or refs):
        raise UserError(f"--per-channel: a record with {'--input' if inputs else '--references'}"
                        " is identified jointly over its channels")
    if method in AMBIENT and excitation == "impulse":
        raise UserError(f"--method {method}: takes ambient records; pass --excitation ambient")
    if len(names) > 1 and not per_channel and method not in BUILTIN_MIMO \
            and excitation == "impulse":
        raise UserError(f"--method {method}: takes one channel; the {len(names)} channels are "
                        f"identified jointly by {' or '.join(BUILTIN_MIMO)}, or pass "
                        "--per-channel")
    options = {"order": order, "orders": diagram, "columns": columns, "method": method,
               "tol_frequency": tol_frequency, "tol_damping": tol_damping, "min_mac": min_mac,
               "min_stable": min_stable, "uncertainty": uncertainty, "seed": seed,
               "confidence": confidence, "detrend": detrend.value, "noise": noise.value}
    # the new options go to bench.identify only when given, so that an impulse record's
    # identification is the call it always was
    markov = _Markov(markov).value
    for key, value, default in (("excitation", excitation, "impulse"), ("references", refs, None),
                                ("lags", lags, None), ("inputs", inputs, None),
                                ("markov", markov, "okid"), ("observer", observer, None)):
        if value != default:
            options[key] = value
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", IdentifyWarning)
            result = _identify(rec.samples, dt=rec.dt, axis=0,
                               channel_axis=None if per_channel else 1,
                               channel_names=None if per_channel else names,
                               progress=progress, **options)
    except ValueError as exc:
        raise UserError(_identify_message(exc, data, typed)) from None
    finally:
        progress.close()
    for w in caught:
        if issubclass(w.category, IdentifyWarning):
            text = str(w.message)
            if per_channel and getattr(w.message, "record", None) is not None:
                text = f"channel {names[w.message.record]}: {w.message.note}"
            warn(text)
    if plot_path is not None:
        from ..plotting import save

        fig = _identify_figure(result, names, per_channel)
        try:
            save(fig, plot_path.with_suffix(""), (plot_path.suffix.lower()[1:],))
        except OSError as exc:
            raise UserError(f"--plot {plot}: {exc.strerror or exc}") from None
    if fmt == "json":
        from ..jsonout import dumps

        typer.echo(dumps(result.to_dict(rec, file=data, per_channel=per_channel), indent=1))
    elif fmt == "csv":
        typer.echo(_identify_csv(result, names, per_channel))
    else:
        typer.echo(result.to_text(rec, file=data, per_channel=per_channel, show=show))


# ------------------------------------------------------------------ renderers of the result


def _identify_csv(result, names, per_channel) -> str:
    """The tidy table of :meth:`bench.api.Identification.to_frame`, in its column order."""
    import csv
    import io

    frame = result.to_frame(per_channel=per_channel, channels=names)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(frame.columns)
    for row in frame.itertuples(index=False):
        writer.writerow([repr(float(v)) if isinstance(v, float) else v for v in row])
    return buf.getvalue().rstrip("\n")


def _identify_figure(result, names, per_channel):
    from ..plotting import plot_singular_values, plot_stabilisation

    recs = result.records
    if recs[0].stabilisation is None:
        labels = names if per_channel else [", ".join(names)]
        return plot_singular_values({lab: r.singular_values for lab, r in
                                     zip(labels, recs, strict=True)}, recs[0].order)
    titles = names if per_channel else [", ".join(names) if len(names) > 1 else names[0]]
    return plot_stabilisation([(t, r) for t, r in zip(titles, recs, strict=True)])


