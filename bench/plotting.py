"""Figures rendered from a run's tables; nothing here computes what the tables do not hold."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
from matplotlib.figure import Figure

from .files import atomic_write

_LINESTYLES = ["-", "--", ":", "-."]
_COLOURS = ["tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange", "tab:brown"]


#: Metadata that would make the files differ from run to run (dates, versions) left out.
_METADATA = {"png": {"Software": None},
             "pdf": {"CreationDate": None, "Producer": None, "Creator": None}}


def save(fig: Figure, stem: Path, formats: tuple[str, ...] = ("png", "pdf")) -> list[Path]:
    """Write ``fig`` as ``stem.<format>`` for each format, atomically; returns the paths."""
    paths = []
    for fmt in formats:
        path = Path(stem).with_suffix("." + fmt)
        atomic_write(path, lambda p, fmt=fmt: fig.savefig(
            p, format=fmt, dpi=150, metadata=_METADATA.get(fmt)))
        paths.append(path)
    return paths


def plot_fig1(differences: pd.DataFrame, title: str | None = None) -> Figure:
    """The Note's Fig. 1: method minus reference of mean damping and of RMS damping error.

    Shaded bands are the tables' paired 95 % intervals (``*_ci_low`` / ``*_ci_high``), where
    present.

    Parameters
    ----------
    differences : DataFrame
        ``differences.csv`` of a run.
    title : str, optional

    Returns
    -------
    Figure
    """
    pairs_all = list(dict.fromkeys(zip(differences.method, differences.reference, strict=True)))
    if len(pairs_all) > 1:
        return _plot_many(differences, title)
    fig = Figure(figsize=(11, 4.2), layout="constrained")
    axes = fig.subplots(1, 2)
    panels = [("diff_mean_damping", "mean damping ratio"), ("diff_rms_damping", "RMS damping error")]
    snrs = list(dict.fromkeys(differences.snr_db))
    modes = sorted(differences["mode"].unique())
    pairs = list(dict.fromkeys(zip(differences.method, differences.reference, strict=True)))
    # points where some realisations failed (fewer paired estimates) are marked with x
    full = differences["paired"].max() if "paired" in differences else 0
    failures_marked = "paired" in differences and (differences["paired"] < full).any()
    many = len(pairs) > 1
    for ax, (col, label) in zip(axes, panels, strict=True):
        for (method, _), grp in differences.groupby(["method", "reference"], sort=False):
            for i, snr in enumerate(snrs):
                for j, mode in enumerate(modes):
                    sel = grp[(grp.snr_db == snr) & (grp["mode"] == mode)].sort_values("columns")
                    prefix = f"{method.upper()}, " if many else ""
                    colour = _COLOURS[j % len(_COLOURS)]
                    ax.plot(
                        sel["columns"], sel[col],
                        linestyle=_LINESTYLES[i % len(_LINESTYLES)], color=colour,
                        label=f"{prefix}mode {mode}, {snr:g} dB",
                    )
                    if col + "_ci_low" in sel:
                        ax.fill_between(sel["columns"], sel[col + "_ci_low"],
                                        sel[col + "_ci_high"], color=colour, alpha=0.15,
                                        linewidth=0)
                    if "paired" in sel:
                        short = sel[sel["paired"] < full]
                        ax.plot(short["columns"], short[col], "x", color=colour, markersize=6)
        ax.axhline(0.0, color="black", linewidth=0.8)
        ax.set_xlabel("Hankel column count c (columns of $H_1$)")
        what = " / ".join(f"{m.upper()} − {r.upper()}" for m, r in pairs) or "difference"
        ax.set_ylabel(f"{what} of {label} (dimensionless)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=2)
    if failures_marked:
        fig.text(0.01, 0.01, "x: points where some realisations failed (see summary.csv)",
                 fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


def _plot_many(differences: pd.DataFrame, title: str | None) -> Figure:
    """Several methods against one reference: a row per SNR, colour per method, style per mode."""
    snrs = list(dict.fromkeys(differences.snr_db))
    modes = sorted(differences["mode"].unique())
    fig = Figure(figsize=(11, 3.4 * len(snrs)), layout="constrained")
    axes = fig.subplots(len(snrs), 2, squeeze=False, sharex=True)
    ref = str(differences.reference.iloc[0]).upper()
    for r, snr in enumerate(snrs):
        for c, (col, label) in enumerate((("diff_mean_damping", "mean damping"),
                                          ("diff_rms_damping", "RMS damping error"))):
            ax = axes[r][c]
            for k, (method, grp) in enumerate(differences.groupby("method", sort=False)):
                for j, mode in enumerate(modes):
                    sel = grp[(grp.snr_db == snr) & (grp["mode"] == mode)].sort_values("columns")
                    ax.plot(sel["columns"], sel[col], color=_COLOURS[k % len(_COLOURS)],
                            linestyle=_LINESTYLES[j % len(_LINESTYLES)],
                            label=f"{method.upper()}, mode {mode}")
            ax.axhline(0.0, color="black", linewidth=0.8)
            # symmetric log: methods that differ by 1e-4 and by 1 share one axis
            ax.set_yscale("symlog", linthresh=1e-4)
            ax.set_title(f"{snr:g} dB", fontsize=9)
            ax.set_ylabel(f"method − {ref} of {label}\n(symmetric log, linear below 1e-4)")
            ax.grid(alpha=0.3)
            if r == len(snrs) - 1:
                ax.set_xlabel("Hankel column count c (columns of $H_1$)")
    axes[0][0].legend(fontsize=7, ncol=2)
    if title:
        fig.suptitle(title)
    return fig


def plot_efficiency(summary: pd.DataFrame, title: str | None = None) -> Figure:
    """RMS damping error over sqrt(CRB) against the column count: a panel per (mode, SNR).

    Parameters
    ----------
    summary : DataFrame
        ``summary.csv`` of a run (needs ``efficiency_damping``).
    title : str, optional
    """
    snrs = list(dict.fromkeys(summary.snr_db))
    modes = sorted(summary["mode"].unique())
    methods = list(dict.fromkeys(summary.method))
    fig = Figure(figsize=(3.6 * len(snrs), 3.0 * len(modes)), layout="constrained")
    axes = fig.subplots(len(modes), len(snrs), squeeze=False, sharex=True)
    for r, mode in enumerate(modes):
        for c, snr in enumerate(snrs):
            ax = axes[r][c]
            for k, method in enumerate(methods):
                sel = summary[(summary.snr_db == snr) & (summary["mode"] == mode)
                              & (summary.method == method)].sort_values("columns")
                ax.plot(sel["columns"], sel["efficiency_damping"], color=_COLOURS[k % 6],
                        label=method.upper())
                short = sel[sel.failures > 0]
                ax.plot(short["columns"], short["efficiency_damping"], "x",
                        color=_COLOURS[k % 6])
            ax.axhline(1.0, color="black", linewidth=0.8)
            ax.set_title(f"mode {mode}, {snr:g} dB", fontsize=9)
            ax.grid(alpha=0.3)
            if r == len(modes) - 1:
                ax.set_xlabel("column count c")
            if c == 0:
                ax.set_ylabel("RMS damping error / sqrt(CRB)")
    axes[0][0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


def plot_singular_values(values: dict, order: int) -> Figure:
    """Singular values of each channel's Hankel matrix (log scale) with the order marked."""
    fig = Figure(figsize=(6, 4), layout="constrained")
    ax = fig.subplots()
    for k, (name, sv) in enumerate(values.items()):
        idx = range(1, len(sv) + 1)
        ax.semilogy(idx, sv, "o-", markersize=3, color=_COLOURS[k % 6], label=str(name))
    ax.axvline(order + 0.5, color="black", linestyle="--", linewidth=0.8,
               label=f"order {order}")
    ax.set_xlabel("index")
    ax.set_ylabel("singular value (units of y)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return fig
