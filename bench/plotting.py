"""Figures rendered from a run's tables; nothing here computes what the tables do not hold.

Conventions shared by every figure of a study:

* **Colours.** Where one method's curves are drawn (the Note's ERA − MSTD), one colour per SNR,
  ordered by value along matplotlib's perceptually uniform *plasma* map (the lowest SNR darkest),
  and one line style per SNR as well, so that a grey print still tells them apart. Where several
  methods are drawn, one colour per method (the same in every figure) and one line style per SNR.
* **Panels and pages.** One row of panels per mode and combination of the study's other keys
  (every key but the one on the horizontal axis); a page holds at most :data:`ROWS_PER_PAGE` rows
  (whole modes) and the efficiency figure at most :data:`SNRS_PER_PAGE` SNR columns. Further pages
  go to files of their own (``STEM-page2.png``, ...), at most :data:`MAX_PAGES` per figure; what
  does not fit is left out and named by :func:`paginate`.
* **One value on the horizontal axis** (a study at one column count, as the suite's): a dot chart,
  one row per method with its interval, instead of lines over a single point.
* **Methods that coincide** (every value drawn agrees to :data:`SAME` of the column's largest)
  are drawn once, and a note names them.
* Shaded bands (or error bars) are the tables' 95 % intervals; ``x`` marks points where some
  realisations failed (no pole) or misidentified the mode (a pole outside its gate); grey bands
  where the Cramér–Rao bound is uninformative (:func:`bench.stats.bound_informative`), which
  draw no efficiency. Axis labels come from :data:`FIELDS`, with units. The legend is at the
  top, under the title.

Figures are :class:`matplotlib.figure.Figure` objects, built without pyplot's global state
(matplotlib is imported only when a figure is drawn), and :func:`save` writes them atomically.
"""

from __future__ import annotations

import math
import re
import textwrap
import zlib
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .files import atomic_write

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure


def __getattr__(name: str):
    # matplotlib is imported when a figure is first drawn, not with this module: the run's main
    # process lays the pages out (paginate) without it
    if name == "Figure":
        from matplotlib.figure import Figure

        return Figure
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


_LINESTYLES = ["-", "--", ":", "-."]
#: Colours of the built-in estimators; other methods get one from _PALETTE by name.
_METHOD_COLOURS = {"era": "tab:blue", "mstd": "tab:red", "ls": "tab:brown", "kung": "tab:green",
                   "tls-esprit": "tab:purple", "mstd-iter": "tab:orange"}
_PALETTE = ["tab:cyan", "tab:olive", "tab:pink", "tab:gray", "darkgoldenrod", "teal", "navy",
            "maroon"]
#: Rows of panels on one page (whole modes: 4 rows of two modes, 3 of three).
ROWS_PER_PAGE = 4
#: SNR columns on one page of the efficiency figure.
SNRS_PER_PAGE = 4
#: Pages a figure may have; rows beyond them are left out, with a warning naming them.
MAX_PAGES = 10
#: Most rows of panels a figure draws in all (two-mode studies; see :func:`paginate`).
MAX_ROWS = ROWS_PER_PAGE * MAX_PAGES
#: Methods whose drawn values agree to this fraction of each column's largest are drawn once.
SAME = 1e-9
#: Metadata that would make the files differ from run to run (dates, versions) left out.
_METADATA = {"png": {"Software": None},
             "pdf": {"CreationDate": None, "Producer": None, "Creator": None}}

#: Axis label (with its unit), short name (panel titles) and unit of the values of each key.
FIELDS = {
    "columns": ("Hankel column count c", "c", ""),
    "column_fraction": ("c / N (column count over record length)", "c/N", ""),
    "samples": ("record length N (samples)", "N", ""),
    "dt": ("sampling interval dt (s)", "dt", "s"),
    "order": ("model order (twice the modes sought)", "order", ""),
    "noise.phi": ("AR(1) φ of the noise", "φ", ""),
    "snr_db": ("SNR (dB)", "SNR", "dB"),
    "mode": ("mode", "mode", ""),
}
_MODE_FIELD = re.compile(r"modes\.([0-9]+)\.(amplitude|frequency|damping)")
#: What a frequency is in: a study's frequency_unit ("rad/s" or "Hz").
_UNITS = ("rad/s", "Hz")


def _field(key: str, unit: str) -> tuple[str, str, str]:
    m = _MODE_FIELD.fullmatch(key)
    if m:
        k, what = m.groups()
        return {"frequency": (f"mode {k} frequency ({unit})", f"mode {k} frequency", unit),
                "damping": (f"mode {k} damping ratio", f"mode {k} damping", ""),
                "amplitude": (f"mode {k} amplitude (units of y)", f"mode {k} amplitude", ""),
                }[what]
    return FIELDS.get(key, (key, key, ""))


def field_label(key: str, unit: str = "rad/s") -> str:
    """The axis label, with its unit, of a table's key column.

    Parameters
    ----------
    key : str
        ``samples``, ``dt``, ``order``, ``noise.phi``, ``modes.K.frequency`` (and
        ``.damping``, ``.amplitude``), ``column_fraction``, ``columns``, ``snr_db`` or ``mode``.
    unit : str
        The study's ``frequency_unit``, the unit of a mode's frequency.
    """
    return _field(key, unit)[0]


def _value(v) -> str:
    if isinstance(v, float | np.floating):
        return f"{float(v):g}"
    return str(v)


def _setting(key: str, value, unit: str) -> str:
    """``N = 400``, ``mode 2 frequency = 1.2 rad/s``, ``10 dB``: a key's value in a title."""
    if key == "snr_db":
        return f"{_value(value)} dB"
    _, name, suffix = _field(key, unit)
    return f"{name} = {_value(value)}" + (f" {suffix}" if suffix else "")


def colour(method: str) -> str:
    """The colour of ``method`` in every figure."""
    if method in _METHOD_COLOURS:
        return _METHOD_COLOURS[method]
    return _PALETTE[zlib.crc32(method.encode()) % len(_PALETTE)]


def snr_colours(snrs) -> dict:
    """One colour per SNR: the plasma map by rank of value, the lowest SNR darkest.

    The map stops at 0.78, short of its pale yellow end, so every colour reads on white.
    """
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    order = sorted(snrs)
    where = np.linspace(0.0, 0.78, len(order)) if len(order) > 1 else [0.0]
    return {s: to_hex(colormaps["plasma"](float(p))) for s, p in zip(order, where, strict=True)}


def save(fig: Figure, stem: Path, formats: tuple[str, ...] = ("png", "pdf")) -> list[Path]:
    """Write ``fig`` as ``stem.<format>`` for each format, atomically; returns the paths.

    The layout is solved once, before the first format is written, and kept for the others.
    """
    stem = Path(stem)
    engine = fig.get_layout_engine()
    if engine is not None and len(formats) > 1:
        engine.execute(fig)  # what savefig's own first draw would do, once for every format
        fig.set_layout_engine("none")
    paths = []
    for fmt in formats:
        path = stem.parent / f"{stem.name}.{fmt}"  # not with_suffix: a stem may hold dots
        atomic_write(path, lambda p, fmt=fmt: fig.savefig(
            p, format=fmt, dpi=150, metadata=_METADATA.get(fmt)))
        paths.append(path)
        fig.set_layout_engine("none")
    return paths


# --------------------------------------------------------------------------- layout


def _groups(table: pd.DataFrame, keys: list[str]) -> list[tuple[tuple, pd.DataFrame]]:
    """Rows of ``table`` by the values of ``keys`` (in order of appearance)."""
    if not keys:
        return [((), table)]
    return [(k if isinstance(k, tuple) else (k,), g)
            for k, g in table.groupby(keys, sort=False)]


def _others(table: pd.DataFrame, x: str, keys: tuple[str, ...]) -> list[str]:
    """The keys that make rows of panels when ``x`` is on the horizontal axis: every key but ``x``.

    The column count counts as a key (through its fraction of the record length, where the study
    gives it so) unless it is ``x``; the SNR never does (it has its own colours or columns).
    """
    column_key = "column_fraction" if "column_fraction" in keys else "columns"
    candidates = [k for k in keys if k != "column_fraction"] + [column_key]
    return [k for k in candidates if k in table and k != x
            and not (x == "columns" and k == "column_fraction")]


def rows_per_page(modes: int) -> int:
    """Rows of panels on a page: whole modes, :data:`ROWS_PER_PAGE` at most (more modes: split)."""
    return modes * (ROWS_PER_PAGE // modes) if 0 < modes <= ROWS_PER_PAGE else ROWS_PER_PAGE


def page_count(rows: int, modes: int, snrs: int = 1, by_snr: bool = False) -> int:
    """Pages of a figure: ``rows`` panel rows of ``modes`` modes, at most :data:`MAX_PAGES`.

    ``snrs`` SNR columns are split over pages too when ``by_snr`` (the efficiency figure).
    """
    kept_rows, kept_snrs = _kept(rows, modes, snrs, by_snr)
    return kept_rows * kept_snrs


def _kept(rows: int, modes: int, snrs: int, by_snr: bool) -> tuple[int, int]:
    """Row chunks and SNR chunks that fit in :data:`MAX_PAGES` pages."""
    row_chunks = max(1, math.ceil(rows / rows_per_page(modes)))
    snr_chunks = max(1, math.ceil(snrs / SNRS_PER_PAGE)) if by_snr else 1
    kept_snrs = min(snr_chunks, MAX_PAGES)
    return min(row_chunks, max(1, MAX_PAGES // kept_snrs)), kept_snrs


def page_stem(stem: str, page: int) -> str:
    """The file stem of page ``page`` (from 1): ``fig1``, then ``fig1-page2``, ..."""
    return stem if page <= 1 else f"{stem}-page{page}"


def paginate(table: pd.DataFrame, x: str = "columns", keys: tuple[str, ...] = (),
             by_snr: bool = False, unit: str = "rad/s") -> tuple[list[pd.DataFrame], str | None]:
    """Split a figure's table into the pages it is drawn on.

    Parameters
    ----------
    table : DataFrame
        ``differences.csv`` or ``summary.csv`` of a run.
    x, keys : str, tuple of str
        As for :func:`plot_differences`.
    by_snr : bool
        The figure has a column of panels per SNR (the efficiency figure): at most
        :data:`SNRS_PER_PAGE` on a page.
    unit : str
        The study's frequency unit (for the message).

    Returns
    -------
    pages : list of DataFrame
        Each page's rows of ``table``: :func:`rows_per_page` rows of panels (mode x the other
        keys, in table order) and, ``by_snr``, up to :data:`SNRS_PER_PAGE` SNRs; at most
        :data:`MAX_PAGES` pages.
    left_out : str or None
        What did not fit, in words (the first and last panel row left out, the SNRs left out);
        None when everything is drawn.
    """
    import pandas as pd

    others = _others(table, x, keys)
    rows = _groups(table, ["mode", *others])
    modes = int(table["mode"].nunique()) if len(table) else 1
    per = rows_per_page(modes)
    snrs = list(dict.fromkeys(table.snr_db))
    by_snr = by_snr and x != "snr_db"
    kept_rows, kept_snrs = _kept(len(rows), modes, len(snrs), by_snr)
    snr_chunks = ([snrs[i:i + SNRS_PER_PAGE] for i in range(0, len(snrs), SNRS_PER_PAGE)]
                  if by_snr else [snrs])
    pages = []
    for r in range(kept_rows):
        chunk = rows[r * per:(r + 1) * per]
        frame = pd.concat([g for _, g in chunk]) if chunk else table
        for snr in snr_chunks[:kept_snrs]:
            pages.append(frame[frame.snr_db.isin(snr)] if by_snr else frame)
    names = ["mode", *others]
    left = []
    dropped = rows[kept_rows * per:]
    if dropped:
        first = _title(names, dropped[0][0], unit)
        last = _title(names, dropped[-1][0], unit)
        left.append(f"{len(dropped)} of {len(rows)} panel rows ({' x '.join(names)}), from "
                    f"'{first}'" + (f" to '{last}'" if len(dropped) > 1 else ""))
    dropped_snrs = [s for c in snr_chunks[kept_snrs:] for s in c]
    if dropped_snrs:
        left.append(f"the SNRs {', '.join(_value(s) for s in dropped_snrs)} dB")
    if not left:
        return pages, None
    return pages, (f"at most {MAX_PAGES} page{'s' if MAX_PAGES != 1 else ''} of {per} panel rows"
                   + (f" and {SNRS_PER_PAGE} SNRs" if by_snr else "")
                   + " are drawn; left out " + " and ".join(left)
                   + ": plot against another key (--x), or run the part you need as a study "
                   "of its own")


def _title(keys: list[str], values: tuple, unit: str) -> str:
    return ", ".join(_setting(k, v, unit) for k, v in zip(keys, values, strict=True))


def coinciding(table: pd.DataFrame, columns: list[str], keys: tuple[str, ...] = ()) -> dict:
    """Methods whose values in ``columns`` equal an earlier method's in every row.

    Equal means within :data:`SAME` of the column's largest magnitude (NaN equal to NaN):
    such methods would be drawn over one another.

    Returns
    -------
    dict
        ``{method: the earlier method it coincides with}``, in table order.
    """
    columns = [c for c in columns if c in table]  # tables of older runs lack some
    if not len(table) or not columns:
        return {}
    index = [k for k in (*keys, "snr_db", "columns", "mode") if k in table]
    values = table[columns].to_numpy(float)
    finite = np.abs(values[np.isfinite(values)])
    scale = float(finite.max()) if finite.size else 0.0
    by = {m: g.set_index(index)[columns].sort_index()
          for m, g in table.groupby("method", sort=False)}
    kept: list[str] = []
    same = {}
    for m, frame in by.items():
        for k in kept:
            other = by[k]
            if frame.index.equals(other.index):
                a, b = frame.to_numpy(float), other.to_numpy(float)
                both_nan = np.isnan(a) & np.isnan(b)
                with np.errstate(invalid="ignore"):
                    close = np.abs(a - b) <= SAME * scale
                if np.all(both_nan | close):
                    same[m] = k
                    break
        else:
            kept.append(m)
    return same


def _same_note(same: dict) -> str | None:
    if not same:
        return None
    parts = []
    for kept in dict.fromkeys(same.values()):
        names = [kept, *(m for m, k in same.items() if k == kept)]
        listed = ", ".join(n.upper() for n in names[:-1]) + " and " + names[-1].upper()
        parts.append(f"{kept.upper()}* stands for {listed}")
    return ("; ".join(parts) + f": their values agree in every panel (to 1e{math.log10(SAME):.0f} "
            "of the largest), so each group is drawn once.")


def _shown(method: str, same: dict) -> str:
    return method.upper() + ("*" if method in same.values() else "")


def _wrap(text: str, width_in: float, fontsize: float) -> str:
    """``text`` broken into lines that fit ``width_in`` inches at ``fontsize`` points."""
    chars = max(16, int(width_in * 72 / (0.58 * fontsize)))
    return "\n".join(textwrap.fill(line, chars) for line in text.split("\n"))


def _page_title(fig: Figure, title: str | None, page: str | None, lines: list[str],
                notes: list[str], width: float) -> None:
    # the page number never broken over two lines
    page = f" (page {page})".replace(" ", "\u00a0") if page else ""
    head = [t for t in [(title or "") + page, *lines] if t]
    if head:
        fig.suptitle(_wrap(head[0], width - 0.4, 12)
                     + "".join("\n" + _wrap(t, width - 0.4, 10) for t in head[1:]),
                     fontsize=12 if len(head) == 1 else 11)
    if notes:
        fig.supxlabel(_wrap(" ".join(notes), width - 0.4, 8), fontsize=8)


def _canvas(width: float, body: float, entries: list) -> tuple[Figure, object]:
    """A figure ``width`` wide with the legend across its top and ``body`` inches of panels.

    The legend has a strip of its own (a subfigure) between the title and the panels, in as
    many columns as fit: constrained layout would put a figure legend and the title in the
    same place. Returns the figure and the subfigure (or figure) to draw the panels in.
    """
    from matplotlib.figure import Figure

    if not entries:
        fig = Figure(figsize=(width, 0.6 + body), layout="constrained")
        return fig, fig
    def inches(label: str) -> float:  # an entry's handle and its text at 8 pt
        return 0.5 + len(label) * 0.6 * 8 / 72

    sizes = [inches(h.get_label()) for h in entries]
    # one row where every entry fits side by side, else columns as wide as the longest
    ncol = (len(entries) if sum(sizes) <= width - 0.4
            else max(1, min(len(entries), int((width - 0.4) / max(sizes)))))
    strip = 0.1 + 0.2 * math.ceil(len(entries) / ncol)
    fig = Figure(figsize=(width, 0.6 + strip + body), layout="constrained")
    top, panels = fig.subfigures(2, 1, height_ratios=(strip, body))
    top.legend(handles=entries, loc="center", ncol=ncol, fontsize=8, frameon=False)
    return fig, panels


#: The colour of the bands where the bound is uninformative.
_UNINFORMATIVE = "0.85"


def _uninformative_bands(ax, x: np.ndarray, mask: np.ndarray, dots: bool = False) -> None:
    """Grey bands over the points ``x[mask]`` (half-way to their neighbours), named if all.

    A dot chart (one value of x) is uninformative as a whole or not at all: named if so.
    """
    if not mask.any():
        return
    if not dots:
        x = np.asarray(x, float)
        step = np.diff(x).min() if len(x) > 1 else 1.0
        for xi in x[mask]:
            ax.axvspan(xi - step / 2, xi + step / 2, color=_UNINFORMATIVE, linewidth=0, zorder=0)
    if mask.all():
        ax.text(0.5, 0.5, "bound uninformative", transform=ax.transAxes, ha="center",
                va="center", fontsize=9, color="0.3",
                bbox={"facecolor": _UNINFORMATIVE, "edgecolor": "none"})


def _entries(lines: list[tuple[str, str, str]], band: str | None, failures: bool,
             dots: bool = False, uninformative: bool = False) -> list:
    """Legend handles: (label, colour, line style) lines, the band and the failure mark."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    out = [Line2D([], [], color=c, linestyle="" if dots else s, marker="o" if dots else None,
                  markersize=4, label=label) for label, c, s in lines]
    if band:
        out.append(Line2D([], [], color="gray", marker="|", linestyle="-", markersize=8,
                          label=band) if dots else Patch(color="gray", alpha=0.25, label=band))
    if failures:
        out.append(Line2D([], [], color="black", marker="x", linestyle="",
                          label="some realisations failed or misidentified"))
    if uninformative:
        out.append(Patch(color=_UNINFORMATIVE, label="bound uninformative"))
    return out


def _line(ax, x, y, lo, hi, short, c: str, style: str, few: bool, gid: str) -> None:
    ax.plot(x, y, color=c, linestyle=style, marker="o" if few else None, markersize=4, gid=gid)
    if lo is not None:
        ax.fill_between(x, lo, hi, color=c, alpha=0.15, linewidth=0)
    if short.any():
        ax.plot(x[short], y[short], "x", color=c, markersize=6)


def _dots(ax, pos, v, lo, hi, short, c: str, gid: str) -> None:
    """Values ``v`` at rows ``pos`` of a dot chart, with their intervals; ``x`` for failures."""
    ok = np.isfinite(v)
    if not ok.any():
        return
    err = np.vstack([np.clip(v - lo, 0, None), np.clip(hi - v, 0, None)])
    err = np.where(np.isfinite(err), err, 0.0)
    for mask, marker in ((ok & ~short, "o"), (ok & short, "x")):
        if mask.any():
            ax.errorbar(v[mask], pos[mask], xerr=err[:, mask], fmt=marker, color=c,
                        markersize=5, capsize=2, elinewidth=1, gid=gid)


def _method_axis(ax, methods: list[str], same: dict) -> None:
    ax.set_yticks(range(len(methods)), [_shown(m, same) for m in methods], fontsize=8)
    ax.set_ylim(len(methods) - 0.5, -0.5)  # the first method on top
    ax.grid(alpha=0.3, axis="x")


def _value_axis(ax, dots: bool, level: float, scale, label: str, methods: list[str],
                same: dict, xlabel: str | None, ylabel: bool) -> None:
    """A panel's reference line at ``level``, its values' ``scale`` and its labels.

    ``scale`` is :func:`_log`, :func:`_symlog` or None. In a dot chart the values run along x
    (labelled ``label``) and the methods down y; in a line chart the values run up y (labelled
    where ``ylabel``) and ``xlabel`` names the x axis.
    """
    (ax.axvline if dots else ax.axhline)(level, color="black", linewidth=0.8)
    if dots:
        _method_axis(ax, methods, same)
    if scale is not None:
        scale(ax, "x" if dots else "y")
    if dots:
        ax.set_xlabel(label, fontsize=8)
        return
    ax.grid(alpha=0.3)
    if ylabel:
        ax.set_ylabel(label, fontsize=8)
    if xlabel:
        ax.set_xlabel(xlabel)


def _single(rows: list[tuple[tuple, pd.DataFrame]], x: str) -> bool:
    """Whether every row of panels has one value of ``x`` (a dot chart is drawn, not lines)."""
    return bool(rows) and all(len(g) and g[x].nunique() == 1 for _, g in rows)


def _at(table: pd.DataFrame, x: str, unit: str) -> str:
    value = table[x].iloc[0]
    if x == "columns":
        return f"at c = {_value(value)}, the study's only column count"
    return f"at {_setting(x, value, unit)}, its only value in the study"


def _row_title(names: list[str], values: tuple, grp: pd.DataFrame, x: str, unit: str,
               named: bool) -> str:
    """A row's title; in a dot chart with ``named``, the row's value of ``x`` too (c = 40)."""
    text = _title(names, values, unit)
    return text + f", {_setting(x, grp[x].iloc[0], unit)}" if named else text


def _xlabel(x: str, xlabel: str | None, unit: str) -> str:
    if x == "columns":
        return xlabel or "Hankel column count c (columns of $H_1$)"
    return field_label(x, unit)


def _log(ax, axis: str) -> None:
    """A log axis for ratios, labelled 0.5, 1, 2, 5, 10 (plain numbers: no mathtext to lay out)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullLocator

    (ax.set_xscale if axis == "x" else ax.set_yscale)("log", nonpositive="clip")
    which = ax.xaxis if axis == "x" else ax.yaxis
    which.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    which.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    which.set_minor_locator(NullLocator())


def _symlog(ax, axis: str) -> None:
    """A symmetric log axis, linear below 1e-4: methods that differ by 1e-4 and by 1 share it.

    Its limits are the data's padded by 6 % of the axis in the scale's own coordinates (the
    default margins are applied to the values, a hair at the log end).
    """
    (ax.set_xscale if axis == "x" else ax.set_yscale)("symlog", linthresh=1e-4)
    box = ax.dataLim
    lo, hi = (box.x0, box.x1) if axis == "x" else (box.y0, box.y1)
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return
    scale = (ax.xaxis if axis == "x" else ax.yaxis).get_transform()
    a, b = scale.transform([lo, hi])
    if not b > a:  # one value, or none (a panel whose differences are all NaN): the defaults
        return
    pad = 0.06 * (b - a)
    limits = scale.inverted().transform([a - pad, b + pad])
    (ax.set_xlim if axis == "x" else ax.set_ylim)(*limits)


#: Columns each figure draws: what must agree for two methods to be drawn once.
_DIFFERENCE_COLUMNS = ["paired", *(f"diff_{q}_damping{s}" for q in ("mean", "rms")
                                   for s in ("", "_ci_low", "_ci_high"))]
_EFFICIENCY_COLUMNS = ["realisations", "failures", "misidentified", "efficiency_damping",
                       "se_rms_damping", "crb_damping"]


def layout(plot: str, table: pd.DataFrame, x: str = "columns", keys: tuple[str, ...] = (),
           unit: str = "rad/s") -> tuple[list[tuple[pd.DataFrame, dict]], str | None]:
    """The pages figure ``plot`` is drawn on, and what does not fit.

    Parameters
    ----------
    plot : str
        ``"plot_differences"`` or ``"plot_efficiency"``.
    table, x, keys, unit
        As for :func:`paginate`.

    Returns
    -------
    pages : list of (DataFrame, dict)
        Each page's rows and the keywords to draw it with, found over the whole table: ``page``
        (``"2 of 3"``, None for a single page), ``same`` (the methods drawn once) and ``only``
        (whether ``x`` has one value in the whole study).
    left_out : str or None
        As for :func:`paginate`.
    """
    columns, by_snr = {"plot_differences": (_DIFFERENCE_COLUMNS, False),
                       "plot_efficiency": (_EFFICIENCY_COLUMNS, True)}[plot]
    pages, left = paginate(table, x, keys, by_snr, unit)
    same = coinciding(table, columns, keys)
    only = bool(len(table)) and table[x].nunique() == 1
    return [(page, {"page": f"{k} of {len(pages)}" if len(pages) > 1 else None, "same": same,
                    "only": only}) for k, page in enumerate(pages, 1)], left


def plot_differences(differences: pd.DataFrame, title: str | None = None, x: str = "columns",
                     keys: tuple[str, ...] = (), xlabel: str | None = None,
                     unit: str = "rad/s", page: str | None = None,
                     same: dict | None = None, only: bool | None = None) -> Figure:
    """Method minus reference of mean damping and of RMS damping error (the Note's Fig. 1).

    Parameters
    ----------
    differences : DataFrame
        ``differences.csv`` of a run, or one page of it (:func:`paginate`).
    title : str, optional
    x : str
        The table column on the horizontal axis: ``columns`` (Fig. 1), ``snr_db`` or a swept
        field.
    keys : tuple of str
        A swept study's key columns; every key other than ``x`` (``columns`` included when
        ``x`` is another) makes rows of panels, one per value.
    xlabel : str, optional
        Label of the horizontal axis when it is the column count (default: the Hankel column
        count); other keys are labelled from :data:`FIELDS`.
    unit : str
        The study's frequency unit (labels of a mode's frequency).
    page : str, optional
        ``"2 of 3"``: shown in the title.
    same : dict, optional
        Methods drawn once (:func:`coinciding`; default: found in ``differences``).
    only : bool, optional
        Whether ``x`` has one value in the whole study (default: in ``differences``); the title
        then says which, else each row of a dot chart names its own.

    Returns
    -------
    Figure
        Two panels per row (mean damping, RMS damping error), a row per mode and combination
        of the other keys; several methods against one reference share a symmetric-log axis.
        With one value of ``x`` in each row, a dot chart of the methods.
    """
    same = coinciding(differences, _DIFFERENCE_COLUMNS, keys) if same is None else same
    others = _others(differences, x, keys)
    rows = _groups(differences, ["mode", *others])
    snrs = [] if x == "snr_db" else list(dict.fromkeys(differences.snr_db))
    methods = [m for m in dict.fromkeys(differences.method) if m not in same]
    ref = str(differences.reference.iloc[0]) if len(differences) else "reference"
    many = len(methods) > 1
    dots = _single(rows, x)
    only = (len(differences) > 0 and differences[x].nunique() == 1) if only is None else only
    # a colour per SNR where the methods do not need the colours
    by_snr = (not many or dots) and bool(snrs)
    snr_c = snr_colours(snrs) if snrs else {}

    def style(i: int) -> str:
        return _LINESTYLES[i % len(_LINESTYLES)] if snrs else "-"

    def paint(method: str, snr) -> str:
        return snr_c[snr] if by_snr and snrs else colour(method)

    width = 11.0
    row_h = min(3.2, max(1.8, 0.7 + 0.24 * len(methods) * max(1, len(snrs)) ** 0.5)) if dots \
        else 3.0
    full = differences["paired"].max() if len(differences) else 0
    failures = bool((differences["paired"] < full).any()) if len(differences) else False
    entries = [(f"{_value(s)} dB", snr_c[s], style(i)) for i, s in enumerate(snrs)] if by_snr \
        else [(f"{_shown(m, same)} − {ref.upper()}", colour(m), "-") for m in methods]
    if not by_snr and snrs:
        entries += [(f"{_value(s)} dB", "black", style(i)) for i, s in enumerate(snrs)]
    fig, body = _canvas(width, 0.6 + row_h * len(rows),
                        _entries(entries, "95 % paired interval", failures, dots))
    axes = body.subplots(len(rows), 2, squeeze=False, sharex=not dots, sharey=dots)
    few = differences[x].nunique() < 4 if len(differences) else True
    pair = "method" if many else _shown(methods[0], same) if methods else "method"
    for r, (values, grp) in enumerate(rows):
        for c, (col, what) in enumerate((("diff_mean_damping", "mean damping ratio"),
                                         ("diff_rms_damping", "RMS damping error"))):
            ax = axes[r][c]
            label = f"{pair} − {ref.upper()} of {what}"
            if many:
                label += "\n(symmetric log, linear below 1e-4)"
            for j, method in enumerate(methods):
                for i, snr in enumerate(snrs or [None]):
                    sel = grp[grp.method == method]
                    if snr is not None:
                        sel = sel[sel.snr_db == snr]
                    sel = sel.sort_values(x)
                    v, lo, hi = (sel[k].to_numpy(float) for k in
                                 (col, col + "_ci_low", col + "_ci_high"))
                    short = (sel["paired"] < full).to_numpy()
                    gid = f"{method}|{_value(snr) if snr is not None else ''}"
                    if dots:
                        k = max(1, len(snrs))
                        offset = (i - (k - 1) / 2) * min(0.25, 0.6 / k)
                        _dots(ax, np.full(len(v), j + offset), v, lo, hi, short,
                              paint(method, snr), gid)
                    else:
                        _line(ax, sel[x].to_numpy(), v, lo, hi, short, paint(method, snr),
                              style(i), few, gid)
            _value_axis(ax, dots, 0.0, _symlog if many else None, label, methods, same,
                        _xlabel(x, xlabel, unit) if r == len(rows) - 1 else None, True)
            text = _row_title(["mode", *others], values, grp, x, unit, dots and not only)
            ax.set_title(_wrap(text, width / 2 - 0.6, 9), fontsize=9)
    _page_title(fig, title, page, [_at(differences, x, unit)] if dots and only else [],
                [n for n in [_same_note(same)] if n], width)
    return fig


def plot_efficiency(summary: pd.DataFrame, title: str | None = None, x: str = "columns",
                    keys: tuple[str, ...] = (), xlabel: str | None = None,
                    unit: str = "rad/s", page: str | None = None,
                    same: dict | None = None, only: bool | None = None) -> Figure:
    """Each method's RMS damping error over sqrt(CRB), with its 95 % interval.

    Parameters
    ----------
    summary : DataFrame
        ``summary.csv`` of a run (needs ``efficiency_damping``), or one page of it.
    title, x, keys, xlabel, unit, page
        As for :func:`plot_differences`.
    same, only : dict, bool, optional
        As for :func:`plot_differences` (found in ``summary`` by default).

    Returns
    -------
    Figure
        A row per mode (and combination of the other keys), a column per SNR (one SNR, or the
        SNR on the horizontal axis: the rows two abreast); the band is ``(rms +- t(0.975, n - 1) se_rms) /
        crb``. A logarithmic axis where the ratios span more than a decade; with one value of
        ``x`` in each row, a dot chart of the methods.
    """
    from .stats import t_critical

    same = coinciding(summary, _EFFICIENCY_COLUMNS, keys) if same is None else same
    others = _others(summary, x, keys)
    rows = _groups(summary, ["mode", *others])
    snrs = [None] if x == "snr_db" else list(dict.fromkeys(summary.snr_db))
    methods = [m for m in dict.fromkeys(summary.method) if m not in same]
    dots = _single(rows, x)
    only = (len(summary) > 0 and summary[x].nunique() == 1) if only is None else only
    # one column of panels (one SNR, or the SNR on the axis) is laid out two rows abreast
    wrap = len(snrs) == 1 and len(rows) > 1
    ncols = 2 if wrap else len(snrs)
    grid = math.ceil(len(rows) / 2) if wrap else len(rows)
    width = max(7.0, min(1.5 + 3.4 * ncols, 14.0))
    row_h = min(3.2, max(1.8, 0.7 + 0.24 * len(methods))) if dots else 2.8
    few = summary[x].nunique() < 4 if len(summary) else True
    # tables written before misidentifications and the bound's informativeness were recorded
    wrong = summary["misidentified"] if "misidentified" in summary else 0 * summary.failures
    informative = (summary["bound_informative"] if "bound_informative" in summary
                   else 1 + 0 * summary.failures).astype(bool)
    drawn = summary[summary.method.isin(methods)]
    ratio = drawn.efficiency_damping[informative[drawn.index]].to_numpy(float)
    ratio = ratio[np.isfinite(ratio) & (ratio > 0)]
    log = ratio.size > 0 and ratio.max() > 10 * ratio.min()
    failures = bool((drawn.failures + wrong[drawn.index] > 0).any())
    entries = [] if dots else [(_shown(m, same), colour(m), "-") for m in methods]
    fig, body = _canvas(width, 0.6 + row_h * grid,
                        _entries(entries, "95 % interval", failures, dots,
                                 not informative[drawn.index].all()))
    axes = body.subplots(grid, ncols, squeeze=False, sharex=not dots, sharey=dots)
    if wrap and len(rows) % 2:  # an odd row out: the panel above the gap shows its x axis
        axes[-1][1].remove()
        axes[-2][1].xaxis.set_tick_params(labelbottom=True)
    for r, (values, grp) in enumerate(rows):
        for c, snr in enumerate(snrs):
            ax = axes[r // 2][r % 2] if wrap else axes[r][c]
            bottom = r + 2 >= len(rows) if wrap else r == len(rows) - 1
            left = r % 2 == 0 if wrap else c == 0
            for j, method in enumerate(methods):
                sel = grp[grp.method == method]
                if snr is not None:
                    sel = sel[sel.snr_db == snr]
                sel = sel.sort_values(x)
                n = (sel.realisations - sel.failures - wrong[sel.index]).to_numpy(float)
                with np.errstate(invalid="ignore", divide="ignore"):
                    half = t_critical(n) * sel.se_rms_damping.to_numpy(float) \
                        / sel.crb_damping.to_numpy(float)
                off = ~informative[sel.index].to_numpy()
                eff = np.where(off, np.nan, sel.efficiency_damping.to_numpy(float))
                short = (sel.failures + wrong[sel.index] > 0).to_numpy() & ~off
                gid = f"{method}|{_value(snr) if snr is not None else ''}"
                if dots:
                    _dots(ax, np.full(len(eff), float(j)), eff, eff - half, eff + half, short,
                          colour(method), gid)
                else:
                    _line(ax, sel[x].to_numpy(), eff, eff - half, eff + half, short,
                          colour(method), "-", few, gid)
            first = grp if snr is None else grp[grp.snr_db == snr]
            first = first.drop_duplicates(x).sort_values(x)
            _uninformative_bands(ax, first[x].to_numpy(), ~informative[first.index].to_numpy(),
                                 dots)
            label = "RMS damping error / sqrt(CRB)" + (" (log)" if log else "")
            _value_axis(ax, dots, 1.0, _log if log else None, label, methods, same,
                        _xlabel(x, xlabel, unit) if bottom else None, left)
            text = _row_title(["mode", *others], values, grp, x, unit, dots and not only) + (
                f", {_value(snr)} dB" if snr is not None else "")
            ax.set_title(_wrap(text, width / ncols - 0.7, 9), fontsize=9)
    _page_title(fig, title, page, [_at(summary, x, unit)] if dots and only else [],
                [n for n in [_same_note(same)] if n], width)
    return fig


#: Leading singular values drawn: enough to see where the signal ends and the noise floor starts.
SV_SHOWN = 48


def plot_singular_values(values: dict, order: int, count: int = SV_SHOWN) -> Figure:
    """The ``count`` leading singular values of each Hankel matrix (log scale), the order marked.

    Parameters
    ----------
    values : dict
        Label (a channel, or the joint record) -> singular values, descending.
    order : int
        Drawn as a dashed line after the order-th value: a drop there supports the order.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4), layout="constrained")
    ax = fig.subplots()
    for k, (name, sv) in enumerate(values.items()):
        sv = np.asarray(sv)[:count]
        ax.semilogy(np.arange(1, len(sv) + 1), sv, "o-", markersize=3,
                    color=_PALETTE[k % len(_PALETTE)], label=str(name))
    ax.axvline(order + 0.5, color="black", linestyle="--", linewidth=0.8,
               label=f"order {order}")
    ax.set_xlabel("index")
    ax.set_ylabel("singular value (units of y)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return fig


#: Marker, colour and label of each stability class of a stabilisation diagram.
_STABILITY_STYLE = {
    "new": (".", "0.65", "new"),
    "frequency": ("1", "tab:blue", "stable frequency"),
    "damping": ("x", "tab:orange", "stable frequency and damping"),
    "shape": ("+", "tab:purple", "stable frequency and shape"),
    "stable": ("o", "tab:red", "stable: frequency, damping (and shape)"),
}


def plot_stabilisation(panels: list, count: int = SV_SHOWN) -> Figure:
    """Stabilisation diagrams: every pole's frequency against its order, by stability class.

    Beside each diagram are the leading singular values on the same vertical scale (index k
    against order k: order n uses the first n). Behind the diagram of an ambient record is the
    first singular value of its output spectral density matrix (right-hand log scale), whose
    peaks the stable columns of poles should stand on.

    Parameters
    ----------
    panels : list of (str, bench.identification.RecordResult)
        A title and a record identified with a diagram (``stabilisation`` set); one row each.

    Returns
    -------
    Figure
        Physical modes are marked by dotted lines at their mean frequency, the order the modes
        are reported from by a dashed line.
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    fig = Figure(figsize=(10, 1.0 + 4.2 * len(panels)), layout="constrained")
    axes = fig.subplots(len(panels), 2, squeeze=False, width_ratios=(4, 1), sharey="row")
    for (title, rec), (ax, sv_ax) in zip(panels, axes, strict=True):
        st = rec.stabilisation
        for cls, (marker, col, _label) in _STABILITY_STYLE.items():
            sel = st.stability == cls
            hollow = cls == "stable"
            ax.plot(st.frequency_hz[sel], st.order[sel], marker, linestyle="", color=col,
                    markersize=5 if hollow else 6, markerfacecolor="none" if hollow else col)
        phys = st.mode > 0
        ax.plot(st.frequency_hz[phys], st.order[phys], "o", linestyle="", color="tab:red",
                markersize=5)
        for m in range(len(rec.poles)):
            ax.axvline(rec.cluster["frequency_mean"][m], color="tab:red", linestyle=":",
                       linewidth=0.8)
        if len(rec.poles):
            listing = "\n".join(f"{m + 1}: {rec.cluster['frequency_mean'][m]:.5g} Hz, "
                                 f"damping {rec.cluster['damping_mean'][m]:.3g}"
                                 for m in range(len(rec.poles)))
            ax.text(0.99, 0.02, "physical modes (mean over orders)\n" + listing,
                    transform=ax.transAxes, ha="right", va="bottom", fontsize=7,
                    bbox={"facecolor": "white", "edgecolor": "0.7", "alpha": 0.9})
        ax.axhline(rec.order, color="black", linestyle="--", linewidth=0.7)
        spec = getattr(rec, "spectrum", None)
        if spec is not None:  # an ambient record: its spectrum behind the poles
            psd = ax.twinx()
            psd.semilogy(spec["frequency_hz"], spec["first"], color="tab:green", linewidth=0.9,
                         alpha=0.7)
            psd.set_ylabel("first singular value of the PSD matrix\n(units of y squared per Hz)",
                           fontsize=8, color="tab:green")
            ax.set_zorder(psd.get_zorder() + 1)
            ax.patch.set_visible(False)
        ax.set_xlim(0.0, 0.5 / rec.dt)
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel("model order")
        ax.set_title(f"{title}: {rec.method.upper()}, columns {rec.columns}, "
                     f"{len(rec.poles)} physical mode(s), reported at order {rec.order}",
                     fontsize=9)
        ax.grid(alpha=0.3)
        sv = np.asarray(rec.singular_values)[:max(count, max(st.orders))]
        sv_ax.semilogx(sv, np.arange(1, len(sv) + 1), "o-", markersize=3, color="tab:gray")
        sv_ax.axhline(rec.order, color="black", linestyle="--", linewidth=0.7)
        sv_ax.set_xlabel("k-th singular value\n(k on the order axis)")
        sv_ax.grid(alpha=0.3, which="both")
        top = max(max(st.orders), rec.order) + 1
        ax.set_ylim(0.0, top)
    handles = [Line2D([], [], marker=m, linestyle="", color=c,
                      markerfacecolor="none" if k == "stable" else c, label=lab)
               for k, (m, c, lab) in _STABILITY_STYLE.items()]
    handles.append(Line2D([], [], marker="o", linestyle="", color="tab:red",
                          label="stable, in a physical mode (dotted: its mean frequency)"))
    handles.append(Line2D([], [], linestyle="--", color="black", linewidth=0.7,
                          label="order the modes are reported from"))
    if any(getattr(rec, "spectrum", None) is not None for _, rec in panels):
        handles.append(Line2D([], [], color="tab:green", linewidth=0.9,
                              label="first singular value of the output PSD matrix (Welch)"))
    fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize=8, frameon=False)
    return fig


__all__ = ["FIELDS", "MAX_PAGES", "MAX_ROWS", "ROWS_PER_PAGE", "SNRS_PER_PAGE", "coinciding",
           "colour", "field_label", "layout", "page_count", "page_stem", "paginate", "plot_differences",
           "plot_efficiency", "plot_singular_values", "plot_stabilisation", "rows_per_page",
           "save", "snr_colours"]
