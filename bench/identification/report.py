"""An identification as data and as text: the document, the table and the report of ``identify``.

:meth:`bench.api.Identification.to_dict` (the JSON document of ``identify --format json``),
:meth:`~bench.api.Identification.to_frame` (the table of ``--format csv``) and
:meth:`~bench.api.Identification.to_text` (the report ``identify`` prints) are these functions.
They compute nothing: every number is the result's, as a Python float (NaN and infinity left as
floats, for the writer of the document to encode).
"""

from __future__ import annotations

import numpy as np

from .bootstrap import ESTIMATOR_LIMIT


def _limited_mark(u: dict, m: int) -> str:
    """``  * f d`` after a mode's uncertainty row where its interval is estimator-limited."""
    which = [q[0] for q in ("frequency", "damping") if u[f"{q}_estimator_limited"][m]]
    return "  * " + " ".join(which) if which else ""


def _f(v) -> float:
    return float(v)


def _phase(v) -> float:
    """The phase of a complex number in degrees; NaN where it is not finite."""
    return float(np.degrees(np.angle(v))) if np.isfinite(v) else np.nan


def _mode_order(rec, m: int) -> int:
    """The order mode ``m``'s pole is taken at (the record's order where not per mode)."""
    return int(rec.mode_order[m]) if rec.mode_order is not None else int(rec.order)


def channel_names(result, record=None, per_channel: bool = False) -> list[str]:
    """The channels of the identified file or array: the record's, else the result's.

    ``per_channel``: each record of the batch was one channel of ``record``, identified alone.
    """
    settings = getattr(result, "settings", None)
    if record is not None and not (settings is not None and settings.inputs):
        return list(record.channels)
    if per_channel:
        return [f"ch{k + 1}" for k in range(len(result.records))]
    return list(result.channel_names)


def to_dict(result, record=None, *, file=None, per_channel: bool = False) -> dict:
    """The identification as a plain document (``identify --format json``): see the method."""
    names = channel_names(result, record, per_channel)
    settings = result.settings
    records = []
    for k, r in enumerate(result.records):
        chans = [names[k]] if per_channel else list(names)
        modes = []
        for m in range(len(r.poles)):
            mode = {"mode": m + 1, "frequency_hz": _f(r.frequency_hz[m]),
                    "damping": _f(r.damping[m]), "order": _mode_order(r, m),
                    "energy": _f(r.energy[m]),
                    "amplitude": {c: _f(abs(r.residues[m, o])) for o, c in enumerate(chans)},
                    "phase_deg": {c: _phase(r.residues[m, o]) for o, c in enumerate(chans)}}
            if len(chans) > 1:
                mode["mpc"] = _f(r.mpc[m])
                mode["shape"] = [{"channel": c, "re": _f(r.shapes[m, o].real),
                                  "im": _f(r.shapes[m, o].imag), "abs": _f(abs(r.shapes[m, o])),
                                  "phase_deg": _phase(r.shapes[m, o])}
                                 for o, c in enumerate(chans)]
            if r.cluster is not None:
                mode["stabilisation"] = {key: (int(v[m]) if key in ("orders_stable",
                                                                      "first_order")
                                               else _f(v[m])) for key, v in r.cluster.items()}
            if r.uncertainty is not None:
                u = r.uncertainty
                mode["uncertainty"] = {
                    q: {"std": _f(u[f"{q}_std"][m]), "bias": _f(u[f"{q}_bias"][m]),
                        "ci_low": _f(u[f"{q}_low"][m]), "ci_high": _f(u[f"{q}_high"][m]),
                        "crb": _f(u[f"{q}_crb"][m]),
                        "estimator_limited": bool(u[f"{q}_estimator_limited"][m])}
                    for q in ("frequency", "damping")}
                mode["uncertainty"]["failures"] = int(u["failures"][m])
            modes.append(mode)
        out = {"channels": chans, "order": int(r.order), "rank": r.rank,
               "noise_sigma": {c: _f(s) for c, s in zip(chans, r.noise_sigma, strict=True)},
               "modes": modes, "singular_values": [_f(v) for v in r.singular_values[:48]]}
        if len(chans) > 1:
            out["mac"] = [[_f(v) for v in row] for row in r.mac]
        if r.stabilisation is not None:
            st = r.stabilisation
            out["stabilisation"] = {
                "orders": list(st.orders), "min_stable": st.min_stable,
                "tol_frequency": settings.tol_frequency, "tol_damping": settings.tol_damping,
                "min_mac": settings.min_mac,
                "poles": [{"order": int(o), "frequency_hz": _f(f), "damping": _f(d),
                           "stability": str(c), "mode": int(md)}
                          for o, f, d, c, md in zip(st.order, st.frequency_hz, st.damping,
                                                    st.stability, st.mode, strict=True)]}
        if r.uncertainty is not None and r.uncertainty["noise"]["model"] in ("ambient",
                                                                             "forced"):
            nz = r.uncertainty["noise"]
            out["bootstrap"] = {"replicates": r.uncertainty["replicates"],
                                "seed": r.uncertainty["seed"],
                                "confidence": r.uncertainty["confidence"],
                                **{k: v for k, v in nz.items() if k != "noise_var"}}
            if "noise_var" in nz:
                out["bootstrap"]["noise_var"] = {c: _f(v) for c, v in
                                                 zip(chans, nz["noise_var"], strict=True)}
        elif r.uncertainty is not None:
            nz = r.uncertainty["noise"]
            out["bootstrap"] = {"replicates": r.uncertainty["replicates"],
                                "seed": r.uncertainty["seed"],
                                "confidence": r.uncertainty["confidence"],
                                "noise": {
                                    "model": nz["model"], "lags": nz["lags"],
                                    "level": nz["level"],
                                    "channels": [{"channel": c, "ar_order": nz["order"][o],
                                                  "reflection": [_f(v) for v in
                                                                 nz["reflection"][o]],
                                                  "ljung_box_q": _f(nz["ljung_box_q"][o]),
                                                  "ljung_box_p": _f(nz["ljung_box_p"][o]),
                                                  "innovations_p": _f(nz["innovations_p"][o])}
                                                 for o, c in enumerate(chans)]}}
        out["warnings"] = list(r.warnings)
        records.append(out)
    head = {}
    if record is not None:
        head = {"file": str(file) if file is not None else None,
                "samples": int(record.samples.shape[0]), "dt": record.dt,
                "dt_source": record.dt_source, "start_s": record.start,
                "notes": list(record.notes)}
    else:
        head = {"samples": int(result.records[0].samples), "dt": result.records[0].dt}
    extra = {}
    if settings.excitation != "impulse" or settings.inputs:
        seq = result.records[0].sequence
        extra = {"excitation": settings.excitation}
        if settings.inputs:
            extra["sequence"] = {k: v for k, v in seq.items() if k != "feedthrough"}
            extra["sequence"]["inputs"] = [record.channels[k] if record is not None else k
                                           for k in settings.inputs]
        else:
            extra["sequence"] = dict(seq)
            extra["sequence"]["references"] = [names[k] for k in seq["references"]]
    return {**head, "channels": list(names), "method": settings.method, **extra,
            "identification": "per-channel" if per_channel else "joint",
            "columns": int(result.columns), "detrend": settings.detrend, "records": records}


def frame_rows(rec, names, record) -> list[dict]:
    """The rows of :meth:`bench.api.Identification.to_frame` for one record (``record``: its index)."""
    rows = []
    p = rec.shapes.shape[1]
    for m in range(len(rec.poles)):
        for o in range(p):
            row = {} if record is None else {"record": record}
            row.update(channel=names[o], mode=m + 1,
                       frequency_hz=float(rec.frequency_hz[m]), damping=float(rec.damping[m]),
                       order=_mode_order(rec, m), energy=float(rec.energy[m]),
                       amplitude=float(abs(rec.residues[m, o])),
                       phase_deg=_phase(rec.residues[m, o]))
            if p > 1:
                phi = rec.shapes[m, o]
                row.update(shape_re=float(phi.real), shape_im=float(phi.imag),
                           shape_abs=float(abs(phi)), shape_phase_deg=_phase(phi),
                           mpc=float(rec.mpc[m]))
            if rec.cluster is not None:
                row.update({k: v[m].item() for k, v in rec.cluster.items()})
            if rec.uncertainty is not None:
                u = rec.uncertainty
                for q in ("frequency", "damping"):
                    row.update({f"{q}_std": float(u[f"{q}_std"][m]),
                                f"{q}_bias": float(u[f"{q}_bias"][m]),
                                f"{q}_ci_low": float(u[f"{q}_low"][m]),
                                f"{q}_ci_high": float(u[f"{q}_high"][m]),
                                f"{q}_crb": float(u[f"{q}_crb"][m]),
                                f"{q}_estimator_limited": bool(u[f"{q}_estimator_limited"][m])})
                row["bootstrap_failures"] = int(u["failures"][m])
            rows.append(row)
    return rows


def to_frame(result, *, per_channel: bool = False, channels=None):
    """The tidy table of every mode (``identify --format csv``): see the method."""
    import pandas as pd

    rows = []
    for k, rec in enumerate(result.records):
        rows += frame_rows(rec, result.channel_names, k if result.batch_shape else None)
    frame = pd.DataFrame(rows)
    if per_channel:
        names = list(channels) if channels is not None else \
            [f"ch{k + 1}" for k in range(len(result.records))]
        frame["channel"] = [names[k] for k in frame.pop("record")] if "record" in frame \
            else names[0]
    return frame


def to_text(result, record=None, *, file=None, per_channel: bool = False, show: int = 10) -> str:
    """The report ``identify`` prints (its default format): see the method."""
    names = channel_names(result, record, per_channel)
    lines = []
    echo = lines.append
    first = result.records[0]
    n = record.samples.shape[0] if record is not None else first.samples
    if record is not None:
        echo(f"{file}: {n} samples x {len(names)} channel(s) ({', '.join(names)}), "
             f"dt = {record.dt:g} s ({record.dt_source})"
             + "".join(f"; {note}" for note in record.notes))
    else:
        echo(f"{n} samples x {len(names)} channel(s) ({', '.join(names)}), dt = {first.dt:g} s")
    how = "per channel" if per_channel else (
        f"jointly ({len(names)} channels, shared poles)" if len(names) > 1 else "")
    seq = first.sequence
    if seq is not None and seq["kind"] == "correlations":
        refs = [names[k] for k in seq["references"]]
        # SSI-dat projects the records' own block Hankel matrix; the others fit correlations
        data = ("the records' block Hankel matrix" if first.method == "ssi-dat"
                else "the correlation functions")
        echo(f"{first.method.upper()} on {data} (lags 1..{seq['lags']}) "
             f"with reference(s) {', '.join(refs)}, columns {result.columns}")
    elif seq is not None:
        ins = [record.channels[k] if record is not None else f"input {k + 1}"
               for k in seq["inputs"]]
        obs = f", observer lags {seq['observer']}" if seq["observer"] else ""
        echo(f"{first.method.upper()} on {seq['count']} Markov parameters "
             f"({seq['markov'].upper()}{obs}) from input(s) {', '.join(ins)}, columns "
             f"{result.columns}")
    else:
        echo(" ".join(filter(None, (first.method.upper(), how))) + f", columns {result.columns} "
             f"(H {n - result.columns} x {result.columns + 1} per channel)")
    for k, r in enumerate(result.records):
        chans = [names[k]] if per_channel else list(names)
        if per_channel:
            echo(f"\nchannel {names[k]}")
        st = r.stabilisation
        fixed = result.settings is None or result.settings.order is not None
        if st is not None:
            echo(f"stabilisation diagram: orders {st.orders[0]}..{st.orders[-1]} "
                 f"({len(st.orders)} orders), {len(r.poles)} physical mode(s) stable in "
                 f">= {st.min_stable} orders; "
                 + (f"modes below from order {r.order}" if fixed
                    else "each mode from the median pole of its cluster, at the order shown"))
        else:
            echo(f"order {r.order}")
        head = f"  {'mode':>4}  {'frequency (Hz)':>15}  {'damping ratio':>13}  {'energy':>9}"
        if len(chans) > 1:
            head += f"  {'MPC':>6}"
        if r.cluster is not None:
            head += f"  {'order':>5}"
            head += f"  {'orders':>6}  {'f mean (Hz)':>12}  {'f spread':>9}  {'d mean':>9}  " \
                    f"{'d spread':>9}"
        echo(head)
        for m in range(len(r.poles)):
            line = (f"  {m + 1:>4}  {r.frequency_hz[m]:>15.8g}  {r.damping[m]:>13.6g}  "
                    f"{r.energy[m]:>9.3g}")
            if len(chans) > 1:
                line += f"  {r.mpc[m]:>6.4f}"
            if r.cluster is not None and not np.isfinite(r.poles[m]):  # warned about
                line = f"  {m + 1:>4}  " + f"(no pole at order {r.order})".rjust(len(line) - 8)
            if r.cluster is not None:
                c = r.cluster
                line += (f"  {_mode_order(r, m):>5d}  {c['orders_stable'][m]:>6d}  "
                         f"{c['frequency_mean'][m]:>12.8g}  {c['frequency_spread'][m]:>9.2g}  "
                         f"{c['damping_mean'][m]:>9.5g}  {c['damping_spread'][m]:>9.2g}")
            echo(line)
        if not len(r.poles):
            echo("  (no mode)")
        if r.uncertainty is not None:
            u = r.uncertainty
            pct = f"{100 * u['confidence']:g} %"
            nz = u["noise"]
            if nz["model"] == "forced":
                echo(f"uncertainty: parametric bootstrap of the identified input-output model "
                     f"(the measured input, white output noise at the residual's level), "
                     f"{u['replicates']} records (seed {u['seed']}), {pct} intervals; CRB = "
                     "sqrt(Cramér-Rao bound) of the output-error model with the input known")
            elif nz["model"] == "ambient":
                echo(f"uncertainty: parametric bootstrap of the identified stochastic model "
                     f"(white modal forces and measurement noise at the identified levels), "
                     f"{u['replicates']} records (seed {u['seed']}), {pct} intervals; CRB = "
                     "sqrt(exact stationary Cramér-Rao bound) of that model")
            else:
                colour = "white noise" if nz["model"] == "white" else "noise " + ", ".join(
                    f"AR({q})" if q else "white" for q in nz["order"]) + \
                    " (fitted to the residual)"
                echo(f"uncertainty: parametric bootstrap, {u['replicates']} records (seed "
                     f"{u['seed']}), {colour}, {pct} intervals; CRB = sqrt(Cramér-Rao bound) "
                     "at the identified modes under the same noise")
            echo(f"  {'mode':>4}  {'f std':>9}  {'f bias':>10}  {pct + ' interval (Hz)':>27}"
                 f"  {'f CRB':>9}  {'d std':>9}  {'d bias':>10}  "
                 f"{pct + ' interval':>21}  {'d CRB':>9}  {'missed':>6}")
            for m in range(len(r.poles)):
                echo(f"  {m + 1:>4}  {u['frequency_std'][m]:>9.3g}  {u['frequency_bias'][m]:>10.3g}"
                     f"  [{u['frequency_low'][m]:>12.8g}, {u['frequency_high'][m]:>12.8g}]"
                     f"  {u['frequency_crb'][m]:>9.3g}  {u['damping_std'][m]:>9.3g}"
                     f"  {u['damping_bias'][m]:>10.3g}  [{u['damping_low'][m]:>9.5g}, "
                     f"{u['damping_high'][m]:>9.5g}]  {u['damping_crb'][m]:>9.3g}  "
                     f"{u['failures'][m]:>6d}" + _limited_mark(u, m))
            if any(u[f"{q}_estimator_limited"].any() for q in ("frequency", "damping")):
                echo(f"  * estimator-limited (f: frequency, d: damping): the bootstrap std is "
                     f"more than {ESTIMATOR_LIMIT:g} times the bound; the interval's coverage is "
                     "not claimed")
        if len(chans) > 1 and len(r.poles):
            echo("mode shapes (unit norm, largest entry real and positive): magnitude "
                 "and phase (deg)")
            width = max(16, *(len(c) for c in chans))
            echo(f"  {'mode':>4}  " + "  ".join(f"{c:>{width}}" for c in chans))
            for m in range(len(r.poles)):
                cells = [f"{abs(v):.4f} ({np.degrees(np.angle(v)):+7.1f})" if np.isfinite(v)
                         else "nan" for v in r.shapes[m]]
                echo(f"  {m + 1:>4}  " + "  ".join(f"{c:>{width}}" for c in cells))
            echo("MAC between the modes")
            echo("  " + " " * 4 + "".join(f"  {j + 1:>6}" for j in range(len(r.poles))))
            for i, row in enumerate(r.mac):
                echo(f"  {i + 1:>4}" + "".join(f"  {v:>6.3f}" for v in row))
        sv = ", ".join(f"{v:.4g}" for v in r.singular_values[:show])
        echo(f"leading singular values: {sv}")
        echo(("measurement-noise standard deviation (beyond the stochastic model's variance): "
              if seq is not None and seq["kind"] == "correlations" else
              "noise standard deviation (residual of the fit): ")
             + ", ".join(f"{c} {s:.4g}" for c, s in zip(chans, r.noise_sigma, strict=True)))
    return "\n".join(lines)
