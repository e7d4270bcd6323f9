"""Figures rendered from a run's tables; nothing here computes what the tables do not hold."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

_LINESTYLES = ["-", "--", ":", "-."]
_COLOURS = ["tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange", "tab:brown"]


def _save(fig, stem: Path) -> list[Path]:
    """Save ``fig`` as ``stem.png`` and ``stem.pdf`` and close it."""
    paths = [stem.with_suffix(".png"), stem.with_suffix(".pdf")]
    # fixed metadata keeps the PDF reproducible (no creation date)
    fig.savefig(paths[0], dpi=150, metadata={"Software": None})
    fig.savefig(paths[1], metadata={"CreationDate": None, "Producer": None, "Creator": None})
    plt.close(fig)
    return paths


def plot_fig1(differences: pd.DataFrame, stem: Path, title: str | None = None) -> list[Path]:
    """The Note's Fig. 1: method minus reference of mean damping and of RMS damping error.

    Parameters
    ----------
    differences : DataFrame
        ``differences.csv`` of a run.
    stem : Path
        Output path without suffix; ``.png`` and ``.pdf`` are written.
    title : str, optional

    Returns
    -------
    list of Path
    """
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    panels = [("diff_mean_damping", "mean damping ratio"), ("diff_rms_damping", "RMS damping error")]
    snrs = list(dict.fromkeys(differences.snr_db))
    modes = sorted(differences["mode"].unique())
    pairs = list(dict.fromkeys(zip(differences.method, differences.reference, strict=True)))
    many = len(pairs) > 1
    for ax, (col, label) in zip(axes, panels, strict=True):
        for (method, _), grp in differences.groupby(["method", "reference"], sort=False):
            for i, snr in enumerate(snrs):
                for j, mode in enumerate(modes):
                    sel = grp[(grp.snr_db == snr) & (grp["mode"] == mode)].sort_values("columns")
                    prefix = f"{method.upper()}, " if many else ""
                    ax.plot(
                        sel["columns"], sel[col],
                        linestyle=_LINESTYLES[i % len(_LINESTYLES)],
                        color=_COLOURS[j % len(_COLOURS)],
                        label=f"{prefix}mode {mode}, {snr:g} dB",
                    )
        ax.axhline(0.0, color="black", linewidth=0.8)
        ax.set_xlabel("Hankel column count c (columns of $H_1$)")
        what = " / ".join(f"{m.upper()} − {r.upper()}" for m, r in pairs) or "difference"
        ax.set_ylabel(f"{what} of {label} (dimensionless)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=2)
    if title:
        fig.suptitle(title)
    return _save(fig, Path(stem))
