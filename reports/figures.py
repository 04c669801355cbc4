"""The report's figures, each rendered by matplotlib as an inline SVG string.

SVG keeps the figures vector graphics both in the browser and in the PDF (WeasyPrint draws
inline SVG as vectors), and inline markup keeps ``report.html`` a single self-contained file.
Figures are built on :class:`matplotlib.figure.Figure` directly, without pyplot, so no global
figure state leaks between reports.
"""
from __future__ import annotations

import hashlib
import io
import re

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from .results import Eigenvalues, StepSizeStudy

TIME_COLUMN = "time"  # of trajectory CSVs and co-simulation results alike
TUBE_SUFFIXES = ("__reference", "__lower", "__upper")
#: More samples than this per line only enlarge the SVG (and slow the PDF): a panel is a few
#: hundred points wide.
MAX_PLOTTED_SAMPLES = 600
FILMSTRIP_FRAMES = 8
FILMSTRIP_FRAMES_PER_ROW = 4
PANELS_PER_ROW = 3
CLOSED_LOOP_SIGNALS = ("x", "theta1", "theta2", "F")
CART_WIDTH, CART_HEIGHT = 0.4, 0.2
INVERTED_UP, GANTRY_UP = 1, -1
_SVG_PREAMBLE = re.compile(r"^.*?(?=<svg)", re.DOTALL)
#: Where matplotlib's SVG defines or refers to an element id: id="...", href="#...", url(#...).
_ID_REFERENCE = re.compile(r'(\bid="|href="#|url\(#)')


def inline_svg(figure: Figure) -> str:
    """Render ``figure`` as an ``<svg>`` element (without the XML prolog) for inlining.

    matplotlib numbers its element ids per figure (``line2d_1``, ``patch_2``), so the figures
    of one document would share ids. Each figure's ids get a prefix from a hash of its content:
    unique per figure, and reproducible (a fixed hash salt and no date). Text stays text
    (``svg.fonttype: none``): smaller than glyph outlines, and searchable in the PDF.
    """
    buffer = io.StringIO()
    with matplotlib.rc_context({"svg.hashsalt": "dipc-report", "svg.fonttype": "none"}):
        # Every figure has a layout of its own; a tight bounding box would draw it twice.
        figure.savefig(buffer, format="svg", metadata={"Date": None})
    svg = _SVG_PREAMBLE.sub("", buffer.getvalue(), count=1)
    prefix = "f" + hashlib.sha1(svg.encode("utf-8")).hexdigest()[:10] + "-"
    return _ID_REFERENCE.sub(lambda match: match.group(1) + prefix, svg)


def signal_name(column: str) -> str:
    """A column's signal without its component prefix (``"plant.theta1"`` -> ``"theta1"``)."""
    return column.rsplit(".", 1)[-1]


def _stride(length: int) -> int:
    """Step between drawn samples so that at most ``MAX_PLOTTED_SAMPLES`` are drawn."""
    return max(1, int(np.ceil(length / MAX_PLOTTED_SAMPLES)))


def _decimated(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.iloc[::_stride(len(frame))]


def tube_signals(frame: pd.DataFrame) -> list[str]:
    """Signals of a trajectory CSV that come with a reference and a tolerance tube."""
    return [column for column in frame.columns
            if all(column + suffix in frame.columns for suffix in TUBE_SUFFIXES)]


def _panel_grid(count: int, title: str) -> tuple[Figure, list]:
    """A figure with ``count`` panels sharing the time axis, up to three per row.

    The margins are fixed (in inches) rather than computed by a layout engine: with fifteen
    panels the constrained layout costs as much as drawing the figure.
    """
    columns = min(count, PANELS_PER_ROW)
    rows = -(-count // columns)
    width, height = 3.2 * columns, 1.7 * rows + 0.6
    figure = Figure(figsize=(width, height))
    figure.subplots_adjust(left=0.75 / width, right=1 - 0.15 / width, bottom=0.5 / height,
                           top=1 - 0.55 / height, wspace=0.45, hspace=0.6)
    grid = figure.subplots(rows, columns, sharex=True, squeeze=False).ravel()
    for unused in grid[count:]:
        unused.set_visible(False)
    for axes in grid[count - columns:count]:
        axes.xaxis.set_tick_params(labelbottom=True)
        axes.set_xlabel("time [s]")
    figure.suptitle(title, fontsize=10)
    return figure, list(grid[:count])


def _tube_use(measured: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> str:
    """How far into its tube a signal goes, as a title suffix (``"  (<= 3% of tube)"``).

    A tube far wider than the deviation looks empty at the signal's scale; the largest
    deviation from the tube's centre, as a share of the half-height, says what the plot cannot
    (above 100% the signal leaves the tube). Samples without a value are ignored.
    """
    deviation, half_height = np.abs(measured - (upper + lower) / 2), (upper - lower) / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        used = np.where(half_height > 0, deviation / half_height,
                        np.where(deviation > 0, np.inf, 0.0))
    used = used[~np.isnan(used)]
    if not used.size:
        return ""
    largest = used.max()
    return ("  (outside a zero-width tube)" if np.isinf(largest)
            else f"  (<= {largest:.0%} of tube)")


def trajectory_figure(frame: pd.DataFrame, title: str) -> str:
    """FMU against truth: one panel per signal with the tolerance tube, reference and measured.

    Samples outside the tube are marked in red, so a failing signal shows where it fails. They
    and the tube's use in the panel title come from every sample; only the drawn lines are
    decimated, so an excursion between drawn samples still shows.
    """
    signals = tube_signals(frame)
    figure, panels = _panel_grid(len(signals), title)
    time = frame[TIME_COLUMN].to_numpy()
    drawn = slice(None, None, _stride(len(frame)))
    for axes, signal in zip(panels, signals):
        measured = frame[signal].to_numpy(dtype=float)
        lower = frame[signal + "__lower"].to_numpy(dtype=float)
        upper = frame[signal + "__upper"].to_numpy(dtype=float)
        axes.fill_between(time[drawn], lower[drawn], upper[drawn], color="#9ecae1", alpha=0.6,
                          linewidth=0, label="tolerance tube")
        axes.plot(time[drawn], frame[signal + "__reference"].to_numpy()[drawn], color="#08519c",
                  linestyle="--", linewidth=1, label="truth")
        axes.plot(time[drawn], measured[drawn], color="#e6550d", linewidth=1, label="FMU")
        outside = np.flatnonzero((measured < lower) | (measured > upper))
        if outside.size:
            outside = outside[::_stride(outside.size)]
            axes.plot(time[outside], measured[outside], "o", color="#cb181d", markersize=2.5,
                      label="outside the tube")
        axes.set_title(f"{signal}{_tube_use(measured, lower, upper)}", fontsize=9)
        axes.tick_params(labelsize=7)
        axes.locator_params(nbins=4)  # fewer ticks: each is several SVG elements to draw
        axes.grid(True, linewidth=0.3)
    panels[0].legend(fontsize=6, loc="best")
    return inline_svg(figure)


def eigenvalue_figure(eigenvalues: Eigenvalues) -> str:
    """Open- and closed-loop eigenvalues in the complex plane, with the imaginary axis."""
    figure = Figure(figsize=(5, 3.6), layout="constrained")
    axes = figure.subplots()
    for values, marker, label in ((eigenvalues.open_loop, "x", "open loop"),
                                  (eigenvalues.closed_loop, "o", "closed loop")):
        if values:
            axes.plot(np.real(values), np.imag(values), marker, linestyle="none",
                      markersize=7, fillstyle="none", label=label)
    axes.axvline(0.0, color="black", linewidth=0.6)
    axes.axhline(0.0, color="black", linewidth=0.3)
    axes.set_xlabel("Re [1/s]")
    axes.set_ylabel("Im [1/s]")
    axes.set_title(eigenvalues.label, fontsize=10)
    axes.grid(True, linewidth=0.3)
    axes.legend(fontsize=8)
    return inline_svg(figure)


def closed_loop_columns(frame: pd.DataFrame) -> list[str]:
    """The first column of each of x, theta1, theta2 and F (any component prefix)."""
    chosen: dict[str, str] = {}
    for column in frame.columns:
        name = signal_name(column)
        if name in CLOSED_LOOP_SIGNALS and name not in chosen:
            chosen[name] = column
    return [chosen[name] for name in CLOSED_LOOP_SIGNALS if name in chosen]


def closed_loop_figure(frame: pd.DataFrame, title: str) -> str:
    """One closed-loop run: a panel per signal of :func:`closed_loop_columns`."""
    columns = closed_loop_columns(frame)
    frame = _decimated(frame)
    figure, panels = _panel_grid(len(columns), title)
    for axes, column in zip(panels, columns):
        axes.plot(frame[TIME_COLUMN], frame[column], color="#3182bd", linewidth=1)
        axes.set_title(column, fontsize=9)
        axes.tick_params(labelsize=7)
        axes.locator_params(nbins=4)
        axes.grid(True, linewidth=0.3)
    return inline_svg(figure)


def mass_positions(x, theta1, theta2, up: int = INVERTED_UP, l1: float = 1.0,
                   l2: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions of the cart and the two pendulum masses.

    Parameters
    ----------
    x, theta1, theta2 : float or array_like
        Cart position [m] and link angles [rad] (``theta2`` relative to the first link).
    up : {1, -1}
        +1 for the inverted pendulum (masses above the cart), -1 for the gantry crane.
    l1, l2 : float
        Link lengths [m].

    Returns
    -------
    cart, m2, m3 : ndarray
        Arrays of shape ``(2, ...)``: horizontal and vertical coordinates [m].
    """
    x, theta1, theta2 = (np.asarray(v, dtype=float) for v in (x, theta1, theta2))
    cart = np.stack([x, np.zeros_like(x)])
    m2 = cart + np.stack([l1 * np.sin(theta1), up * l1 * np.cos(theta1)])
    m3 = m2 + np.stack([l2 * np.sin(theta1 + theta2), up * l2 * np.cos(theta1 + theta2)])
    return cart, m2, m3


def configuration_up(name: str) -> int:
    """-1 for a gantry-crane source (``"gantry"`` in its name), else +1 (inverted)."""
    return GANTRY_UP if "gantry" in name.lower() else INVERTED_UP


def filmstrip_columns(frame: pd.DataFrame) -> dict[str, str] | None:
    """{"x", "theta1", "theta2": column} of a trajectory, or None when one is missing."""
    columns = {}
    for column in frame.columns:
        name = signal_name(column)
        if name in ("x", "theta1", "theta2"):
            columns.setdefault(name, column)
    return columns if len(columns) == 3 else None


def filmstrip_figure(frame: pd.DataFrame, title: str, up: int, l1: float = 1.0,
                     l2: float = 1.0) -> str:
    """Frames of the cart and pendulum at evenly spaced times, in rows of four.

    Every frame shares one scale and a window centred on the cart, so the swing reads
    directly across frames; the cart's travel is given in each frame's label.

    Parameters
    ----------
    frame : DataFrame
        A trajectory with ``time`` and x, theta1, theta2 columns (any component prefix).
    title : str
    up : {1, -1}
        See :func:`mass_positions`.
    l1, l2 : float
        Link lengths [m].

    Returns
    -------
    str
        The inline SVG.
    """
    columns = filmstrip_columns(frame)
    samples = frame.iloc[np.linspace(0, len(frame) - 1, FILMSTRIP_FRAMES).round().astype(int)]
    cart, m2, m3 = mass_positions(samples[columns["x"]], samples[columns["theta1"]],
                                  samples[columns["theta2"]], up, l1, l2)
    reach = l1 + l2 + 0.2
    # Vertical extent from the frames drawn: the upright pendulum needs no room below the
    # rail, the crane none above it, unless a frame swings there.
    heights = np.concatenate([m2[1], m3[1], [-CART_HEIGHT, CART_HEIGHT]])
    bottom, top = heights.min() - 0.2, heights.max() + 0.2
    grid_rows = -(-FILMSTRIP_FRAMES // FILMSTRIP_FRAMES_PER_ROW)
    # Equal axis scales: a frame's height follows from its width and the vertical extent.
    frame_width = 1.8
    frame_height = frame_width * (top - bottom) / (2 * reach)
    figure = Figure(figsize=(frame_width * FILMSTRIP_FRAMES_PER_ROW,
                             (frame_height + 0.45) * grid_rows + 0.4), layout="constrained")
    grid = figure.subplots(grid_rows, FILMSTRIP_FRAMES_PER_ROW, squeeze=False).ravel()
    for index, axes in enumerate(grid[:FILMSTRIP_FRAMES]):
        centre = cart[0, index]
        axes.axhline(0.0, color="#888888", linewidth=0.8)
        axes.add_patch(Rectangle((centre - CART_WIDTH / 2, -CART_HEIGHT / 2), CART_WIDTH,
                                 CART_HEIGHT, facecolor="#636363"))
        axes.plot([centre, m2[0, index], m3[0, index]], [0.0, m2[1, index], m3[1, index]],
                  color="#3182bd", linewidth=2)
        for mass in (m2, m3):
            axes.add_patch(Circle((mass[0, index], mass[1, index]), 0.09, color="#e6550d"))
        axes.set_xlim(centre - reach, centre + reach)
        axes.set_ylim(bottom, top)
        axes.set_aspect("equal")
        axes.set_xticks([])
        axes.set_yticks([])
        axes.set_xlabel(f"t={samples[TIME_COLUMN].iloc[index]:.2f} s\nx={centre:+.2f} m", fontsize=7)
    figure.suptitle(title, fontsize=10)
    return inline_svg(figure)


def step_size_figure(study: StepSizeStudy) -> str:
    """Co-simulation error against communication step, log-log, one line per coupling order."""
    figure = Figure(figsize=(5, 3.6), layout="constrained")
    axes = figure.subplots()
    for order, errors in study.errors.items():
        axes.loglog(study.steps, errors, "o-", markersize=4, label=order)
    axes.set_xlabel("communication step [s]")
    axes.set_ylabel("error")
    axes.grid(True, which="both", linewidth=0.3)
    axes.legend(fontsize=8)
    return inline_svg(figure)

