"""The study figures as a reader sees them: page size, text that never overlaps, a colour per
SNR, labels with units, pages for many panels, a dot chart for one column count.

The figures are drawn from small constructed tables (the plotting module reads nothing else)
and measured through matplotlib's renderer: the pixel size of the written PNG, the bounding box
of every piece of text, the colour of every curve.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from PIL import Image

from bench import plotting

#: What a page may be: pixels at the 150 dpi the figures are written at, and its aspect.
MAX_PIXELS, MIN_PIXELS = 2400, 700
ASPECT = (0.35, 1.6)  # height / width


def _tables(axes: dict | None = None, snrs=(10.0, 5.0, 20.0), columns=(60, 100, 140),
            methods=("era", "mstd"), modes=2, fractions=None, same=()):
    """A (summary, differences) pair laid out as a run writes them, with plausible values.

    ``fractions`` gives the column counts as fractions of the record length (``columns`` is
    then ignored); ``same`` lists methods that are exact copies of ERA (a peer's ERA, say).
    """
    axes = axes or {}
    summary, differences = [], []
    for combo in itertools.product(*axes.values()) if axes else [()]:
        keys = dict(zip(axes, combo, strict=True))
        n = keys.get("samples", 200)
        counts = [(f, round(f * n)) for f in fractions] if fractions else [(None, c)
                                                                            for c in columns]
        for snr, (f, c), method, mode in itertools.product(snrs, counts, methods,
                                                           range(1, modes + 1)):
            base = "era" if method in same else method
            k = methods.index(base) + 1
            eff = 1.0 + 0.1 * k + 0.2 * abs(c - 100) / 100 + 0.05 * mode + 0.01 * (20 - snr)
            row = {**keys, **({"column_fraction": f} if fractions else {}),
                   "snr_db": snr, "columns": c, "method": method, "mode": mode,
                   "realisations": 20, "failures": int(c == counts[0][1] and mode == 2),
                   "mean_damping": 0.02 + 1e-3 * k, "rms_damping": 0.005 * eff,
                   "se_rms_damping": 3e-4, "crb_damping": 0.005,
                   "efficiency_damping": eff}
            summary.append(row)
            if method != "mstd":
                d = 1e-3 * k * (1 + mode) * (25 - snr) / 10 * 100 / c
                differences.append({**{x: row[x] for x in row if x not in (
                    "realisations", "failures", "mean_damping", "rms_damping", "se_rms_damping",
                    "crb_damping", "efficiency_damping")},
                    "reference": "mstd", "paired": 20 - row["failures"],
                    "diff_mean_damping": d, "diff_mean_damping_ci_low": d * 0.8,
                    "diff_mean_damping_ci_high": d * 1.2, "diff_rms_damping": d / 3,
                    "diff_rms_damping_ci_low": -d / 3, "diff_rms_damping_ci_high": d})
    return pd.DataFrame(summary), pd.DataFrame(differences)


def _texts(fig):
    """Every piece of text drawn, with its bounding box in pixels (after the layout)."""
    FigureCanvasAgg(fig)
    fig.set_dpi(150)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    found = []

    def add(t, what):
        if t is not None and t.get_visible() and t.get_text().strip():
            found.append((what, t.get_text(), t.get_window_extent(renderer)))

    for f in [fig, *fig.subfigs]:
        add(f._suptitle, "title")
        add(f._supxlabel, "note")
        for leg in f.legends:
            for t in leg.get_texts():
                add(t, "legend")
    for ax in fig.axes:
        add(ax.title, "panel title")
        add(ax.xaxis.label, "x label")
        add(ax.yaxis.label, "y label")
        add(ax.xaxis.get_offset_text(), "x offset")
        add(ax.yaxis.get_offset_text(), "y offset")
        for axis, what in ((ax.xaxis, "x tick"), (ax.yaxis, "y tick")):
            lo, hi = sorted(axis.get_view_interval())
            span = (hi - lo) * 1e-9
            locs = axis.get_majorticklocs()
            for loc, tick in zip(locs, axis.get_major_ticks(len(locs)), strict=True):
                if lo - span <= loc <= hi + span:  # the ticks drawn, not those beyond the view
                    add(tick.label1, what)
    return found


def _check_readable(fig, path):
    """The page is a page (size and aspect) and no two pieces of text overlap or leave it."""
    plotting.save(fig, path, ("png",))
    width, height = Image.open(f"{path}.png").size
    assert MIN_PIXELS <= width <= MAX_PIXELS and MIN_PIXELS // 2 <= height <= MAX_PIXELS, \
        (width, height)
    assert ASPECT[0] <= height / width <= ASPECT[1], (width, height)
    texts = _texts(fig)
    w, h = fig.bbox.width, fig.bbox.height
    for what, text, box in texts:
        assert box.x0 >= -1 and box.y0 >= -1 and box.x1 <= w + 1 and box.y1 <= h + 1, \
            f"{what} {text!r} leaves the figure"
    for (wa, ta, a), (wb, tb, b) in itertools.combinations(texts, 2):
        overlap_x = min(a.x1, b.x1) - max(a.x0, b.x0)
        overlap_y = min(a.y1, b.y1) - max(a.y0, b.y0)
        assert overlap_x <= 1 or overlap_y <= 1, f"{wa} {ta!r} overlaps {wb} {tb!r}"
    return texts


def _page(plot, table, number, **kw):
    """Page ``number`` (from 0) of figure ``plot``, the page count and what is left out."""
    pages, left = plotting.layout(plot, table, kw.get("x", "columns"), kw.get("keys", ()),
                                  kw.get("unit", "rad/s"))
    page, page_kw = pages[number]
    return getattr(plotting, plot)(page, title="study: 20 realisations, seed 1, frequencies "
                                   "read as rad/s", **kw, **page_kw), len(pages), left


SWEPT = {"samples": [100, 200, 400], "modes.2.frequency": [1.1, 1.2, 1.4]}


@pytest.fixture(scope="module")
def swept():
    return _tables(SWEPT, fractions=(0.3, 0.5))


def test_a_swept_figure_is_pages_of_readable_panels(swept, tmp_path):
    # 3 frequencies x 2 fractions x 2 modes = 12 rows of panels against N: three pages of 4
    summary, differences = swept
    keys = ("samples", "modes.2.frequency", "column_fraction")
    fig, pages, left = _page("plot_differences", differences, 0, x="samples", keys=keys)
    assert pages == 3 and left is None
    texts = _check_readable(fig, tmp_path / "d")
    titles = [t for what, t, _ in texts if what == "panel title"]
    assert len(titles) == 8 and "mode = 1, mode 2 frequency = 1.1 rad/s, c/N = 0.3" in titles
    # the page number is never broken over two lines (its spaces do not break)
    assert any("(page\u00a01\u00a0of\u00a03)" in t for what, t, _ in texts if what == "title")
    legend = [t for what, t, _ in texts if what == "legend"]
    assert legend[:3] == ["10 dB", "5 dB", "20 dB"]
    # the legend is at the top, under the title: above every panel
    top = min(b.y0 for what, _, b in texts if what == "legend")
    assert top > max(b.y1 for what, _, b in texts if what == "panel title")
    fig, pages, left = _page("plot_efficiency", summary, 1, x="samples", keys=keys)
    assert pages == 3 and left is None
    _check_readable(fig, tmp_path / "e")
    # against the SNR there is one column of panels: its rows go two abreast
    fig, pages, left = _page("plot_efficiency", summary, 0, x="snr_db", keys=keys)
    assert pages == 9 and left is None and fig.axes[1].get_title().startswith("mode = 2")
    _check_readable(fig, tmp_path / "s")


def test_each_snr_has_a_colour_of_its_own(swept):
    _, differences = swept
    fig = plotting.plot_differences(differences[differences.samples == 200], x="columns",
                                    keys=("samples", "modes.2.frequency", "column_fraction"))
    colours = {}
    for ax in fig.axes:
        for line in ax.get_lines():
            if line.get_gid():
                method, snr = line.get_gid().split("|")
                colours.setdefault(snr, set()).add(line.get_color())
    assert set(colours) == {"10", "5", "20"} and all(len(c) == 1 for c in colours.values())
    rgb = [np.array(to_rgb(next(iter(c)))) for c in colours.values()]
    # far apart in RGB (the old figures drew 10 and 5 dB in one blue)
    assert min(np.linalg.norm(a - b) for a, b in itertools.combinations(rgb, 2)) > 0.35
    # ordered: the lowest SNR darkest
    lum = {snr: to_rgb(next(iter(c))) @ np.array([0.2126, 0.7152, 0.0722])
           for snr, c in colours.items()}
    assert lum["5"] < lum["10"] < lum["20"]


@pytest.mark.parametrize("key, unit, label", [
    ("samples", "rad/s", "record length N (samples)"),
    ("modes.2.frequency", "rad/s", "mode 2 frequency (rad/s)"),
    ("modes.2.frequency", "Hz", "mode 2 frequency (Hz)"),
    ("modes.1.damping", "rad/s", "mode 1 damping ratio"),
    ("dt", "rad/s", "sampling interval dt (s)"),
    ("noise.phi", "rad/s", "AR(1) φ of the noise"),
    ("order", "rad/s", "model order (twice the modes sought)"),
    ("column_fraction", "rad/s", "c / N (column count over record length)"),
    ("snr_db", "rad/s", "SNR (dB)"),
])
def test_the_axis_is_labelled_with_the_field_and_its_unit(key, unit, label):
    assert plotting.field_label(key, unit) == label
    values = {"samples": [100, 200], "modes.2.frequency": [1.1, 1.3], "modes.1.damping":
              [0.01, 0.02], "dt": [0.1, 0.2], "noise.phi": [0.0, 0.5], "order": [4, 6],
              "column_fraction": None, "snr_db": None}[key]
    summary, _ = _tables({key: values} if values else {}, snrs=(10.0, 5.0), columns=(60, 100),
                         fractions=(0.3, 0.5) if key == "column_fraction" else None, modes=1)
    fig = plotting.plot_efficiency(summary, x=key, unit=unit,
                                   keys=(key,) if values else ("column_fraction",)
                                   if key == "column_fraction" else ())
    assert {ax.get_xlabel() for ax in fig.axes if ax.get_xlabel()} == {label}


def test_many_panels_go_to_pages_and_what_does_not_fit_is_named(tmp_path):
    # 30 values of phi x 2 modes = 60 rows of panels: 10 pages of 4 hold 40
    summary, differences = _tables({"noise.phi": [round(0.03 * i, 2) for i in range(30)]},
                                   snrs=(10.0,), columns=(60, 100))
    pages, left = plotting.paginate(differences, "columns", ("noise.phi",))
    assert len(pages) == plotting.MAX_PAGES == plotting.page_count(60, 2)
    assert [p["noise.phi"].nunique() for p in pages] == [2] * 10
    assert left.startswith("at most 10 pages of 4 panel rows are drawn; left out 20 of 60 panel "
                           "rows (mode x noise.phi), from 'mode = 1, φ = 0.6' to 'mode = 2, φ = 0.87'")
    # the efficiency figure also splits SNRs over pages: 4 to a page
    summary, _ = _tables(snrs=(0.0, 5.0, 10.0, 15.0, 20.0, 25.0), columns=(60, 100))
    pages, left = plotting.paginate(summary, "columns", (), by_snr=True)
    assert [sorted(p.snr_db.unique()) for p in pages] == [[0, 5, 10, 15], [20, 25]]
    assert left is None and plotting.page_count(2, 2, 6, by_snr=True) == 2
    assert [plotting.page_stem("fig1", k) for k in (1, 2, 10)] == ["fig1", "fig1-page2",
                                                                    "fig1-page10"]
    # three modes: pages of whole modes (3 rows), never a mode apart from its point
    _, differences = _tables({"samples": [100, 200, 400]}, snrs=(10.0,), modes=3)
    pages, _ = plotting.paginate(differences, "columns", ("samples",))
    assert [p.samples.unique().tolist() for p in pages] == [[100], [200], [400]]


def test_a_run_names_the_pages_it_will_write():
    from bench import pipeline
    from bench.config import parse_config

    from .helpers import study_doc

    doc = study_doc(snr_db=[float(s) for s in range(0, 30, 5)])
    doc["sweep"]["axes"] = {"samples": [150, 200, 250]}  # 3 points x 2 modes = 6 rows
    names = pipeline.outputs(parse_config(doc))
    figures = sorted(n for n in names if n.endswith(".png"))
    # fig1: 2 pages of rows; efficiency: 2 pages of rows x 2 pages of SNRs (6 SNRs, 4 a page)
    assert figures == ["efficiency-page2.png", "efficiency-page3.png", "efficiency-page4.png",
                       "efficiency.png", "fig1-page2.png", "fig1.png"]


def test_one_column_count_is_a_dot_chart_with_coinciding_methods_drawn_once(tmp_path):
    methods = ("era", "mstd", "kung", "peer-era", "ls")
    summary, differences = _tables(columns=(100,), snrs=(10.0,), methods=methods,
                                   same=("peer-era",))
    fig = plotting.plot_differences(differences, title="note: 200 realisations")
    texts = _check_readable(fig, tmp_path / "d")
    ticks = [t for what, t, _ in texts if what == "y tick"]
    assert ticks[:3] == ["ERA*", "KUNG", "LS"]  # PEER-ERA is ERA's copy: drawn once
    notes = [t for what, t, _ in texts if what == "note"]
    assert len(notes) == 1 and "ERA* stands for ERA and PEER-ERA" in notes[0].replace("\n", " ")
    assert any("at c = 100, the study's only column count" in t
               for what, t, _ in texts if what == "title")
    # no horizontal axis of column counts: the values are on it, each method a row
    assert all("column count" not in ax.get_xlabel() for ax in fig.axes)
    fig = plotting.plot_efficiency(summary, title="note: 200 realisations")
    texts = _check_readable(fig, tmp_path / "e")
    ticks = [t for what, t, _ in texts if what == "y tick"]
    assert ticks[:4] == ["ERA*", "MSTD", "KUNG", "LS"]
    assert plotting.coinciding(summary, ["efficiency_damping", "se_rms_damping"]) == \
        {"peer-era": "era"}
    # one column count in each row but not in the study (the fraction 0.4 of N = 100 and 200):
    # each row names its own, the title claims no single value
    summary, _ = _tables({"samples": [100, 200]}, fractions=(0.4,), snrs=(10.0,))
    fig = plotting.plot_efficiency(summary, keys=("samples", "column_fraction"))
    titles = [ax.get_title() for ax in fig.axes]
    assert "mode = 1, N = 100, c = 40, 10 dB" in titles
    assert "mode = 2, N = 200, c = 80, 10 dB" in titles
    assert fig._suptitle is None and all(ax.get_yticks().size == 2 for ax in fig.axes)


def test_the_note_figure_keeps_its_layout(tmp_path):
    # the Note's grid: two rows (modes) of two panels, one page, titles "mode = 1"
    summary, differences = _tables(columns=tuple(range(60, 141, 2)))
    fig = plotting.plot_differences(differences, title="fig1: 100 realisations, seed 1")
    texts = _check_readable(fig, tmp_path / "fig1")
    assert [t for what, t, _ in texts if what == "panel title"] == ["mode = 1"] * 2 + \
        ["mode = 2"] * 2
    assert Image.open(tmp_path / "fig1.png").size == (1650, math.ceil(150 * (0.6 + 0.3 + 6.6)))


def test_a_panel_whose_differences_are_all_nan_is_drawn_empty(tmp_path):
    """Several methods' differences share a symmetric log axis; a mode no method resolved in two
    realisations has no difference at all, and its panel is drawn with the default limits (the
    padding, applied to an empty or one-point range in the scale's coordinates, overflowed to
    infinite limits, and the run failed while drawing its figures)."""
    methods = ("era", "mstd", "kung", "ls")
    _, differences = _tables(columns=(100,), snrs=(10.0,), methods=methods)
    cols = [c for c in differences if c.startswith("diff_")]
    differences.loc[differences["mode"] == 2, cols] = np.nan
    fig = plotting.plot_differences(differences)
    texts = _check_readable(fig, tmp_path / "d")
    assert texts and all(np.isfinite(ax.get_xlim()).all() for ax in fig.axes)
    # one finite value in the panel (no interval): the same
    one = differences.copy()
    one.loc[(one["mode"] == 2) & (one.method == "era"), "diff_mean_damping"] = 1e-3
    fig = plotting.plot_differences(one)
    assert all(np.isfinite(ax.get_xlim()).all() for ax in fig.axes)
