"""The report's figures: each function builds a matplotlib figure; :func:`render_all` draws them.

Each figure is drawn once, as PNG, and the same image goes into the HTML and the PDF as a
``data:`` URI, so ``report.html`` stays a single self-contained file. Raster, because WeasyPrint
draws an inline SVG node by node: 17 SVG figures took most of a 19 s report. Figures are built
on :class:`matplotlib.figure.Figure` directly, without pyplot, so no global figure state leaks
between reports.
"""
from __future__ import annotations

import base64
import concurrent.futures
import io
import multiprocessing
import os
from dataclasses import dataclass

import matplotlib
import matplotlib.ticker
import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from validation.metrics import (APPLIED_FORCE_COLUMN, CONTROLLER_FORCE_COLUMN, METRIC_LABELS,
                                disturbance_force)

from .results import Eigenvalues, StepSizeStudy

TIME_COLUMN = "time"  # of trajectory CSVs and co-simulation results alike
TUBE_SUFFIXES = ("__reference", "__lower", "__upper")
#: More samples than this per line only slow the drawing: a panel is a few
#: hundred points wide.
MAX_PLOTTED_SAMPLES = 600
FILMSTRIP_FRAMES = 8
FILMSTRIP_FRAMES_PER_ROW = 4
PANELS_PER_ROW = 3
CLOSED_LOOP_SIGNALS = ("x", "theta1", "theta2", "F")
CART_WIDTH, CART_HEIGHT = 0.4, 0.2
INVERTED_UP, GANTRY_UP = 1, -1
#: Raster resolution of the report's figures: sharp on screen and in print at the page's width.
FIGURE_DPI = 110
#: From this many figures on, they are rendered in worker processes (one per core). Measured on
#: the demo's 17 figures (2 cores, load ~3): 3.9 s drawn in this process, 5.5 s in 2 workers,
#: which receive each figure pickled and draw their first with cold font caches.
PARALLEL_FIGURES = 32


@dataclass(frozen=True)
class RenderedFigure:
    """A figure as the report embeds it: a PNG ``data:`` URI, shared by the HTML and the PDF
    (raster: WeasyPrint lays out and draws an image at once, a vector figure node by node); the
    ids (``gid``) of its marked elements (``failing-<scenario>-<panel>``), which the HTML keeps
    as an attribute so that what a figure marks can be checked without reading pixels; and its
    panels' titles and axis labels, the image's text alternative."""

    data_uri: str
    marks: tuple[str, ...]
    labels: tuple[str, ...]


def render_png(figure: Figure) -> RenderedFigure:
    """Draw ``figure`` once, as PNG at :data:`FIGURE_DPI`."""
    buffer = io.BytesIO()
    # Every figure has a layout of its own; a tight bounding box would draw it twice.
    figure.savefig(buffer, format="png", dpi=FIGURE_DPI, metadata={"Software": None})
    marks = tuple(gid for artist in figure.findobj() if (gid := artist.get_gid()))
    labels = tuple(dict.fromkeys(text for axes in figure.axes
                                 for text in (axes.get_title(), axes.get_xlabel(), axes.get_ylabel()) if text))
    return RenderedFigure("data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode("ascii"), marks,
                          labels)


def render_all(figures: list[Figure]) -> list[RenderedFigure]:
    """:func:`render_png` of each figure, in order; from :data:`PARALLEL_FIGURES` on in worker
    processes (forked: they start without importing anything again)."""
    if len(figures) < PARALLEL_FIGURES or (os.cpu_count() or 1) < 2:
        return [render_png(figure) for figure in figures]
    context = multiprocessing.get_context("fork")
    with concurrent.futures.ProcessPoolExecutor(min(os.cpu_count() or 2, len(figures)), mp_context=context) as pool:
        return list(pool.map(render_png, figures))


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


def _panel_grid(count: int, title: str, share_x: bool = True,
                panel_height: float = 1.7) -> tuple[Figure, list]:
    """A figure with ``count`` panels, up to three per row; by default they share the time axis.

    The margins are fixed (in inches) rather than computed by a layout engine: with fifteen
    panels the constrained layout costs as much as drawing the figure.
    """
    columns = min(count, PANELS_PER_ROW)
    rows = -(-count // columns)
    width, height = 3.2 * columns, (panel_height + 0.25) * rows + 0.6
    figure = Figure(figsize=(width, height))
    figure.subplots_adjust(left=0.85 / width, right=1 - 0.15 / width, bottom=0.55 / height,
                           top=1 - 0.55 / height, wspace=0.55, hspace=0.75)
    grid = figure.subplots(rows, columns, sharex=share_x, squeeze=False).ravel()
    for unused in grid[count:]:
        unused.set_visible(False)
    if share_x:
        for axes in grid[count - columns:count]:
            axes.xaxis.set_tick_params(labelbottom=True)
            axes.set_xlabel("time [s]")
    figure.suptitle(title, fontsize=10)
    return figure, list(grid[:count])


def axis_label(name: str, unit: str) -> str:
    """``"theta1 [rad]"``; a dimensionless or unknown unit gives the name alone."""
    return f"{name} [{unit}]" if unit and unit != "1" else name


def tube_fraction_text(fraction: float) -> str:
    """How much of its tube a deviation uses: ``"3% of the tube"``, ``"2.5x the tube"``."""
    if not np.isfinite(fraction):
        return "outside a zero-width tube"
    return f"{fraction:.0%} of the tube" if fraction < 10 else f"{fraction:.3g}x the tube"


def _used_fraction(error: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """Largest |FMU - truth| over the tube's half-height on the same side (samples without a
    value are ignored); above 1 the signal leaves the tube."""
    with np.errstate(divide="ignore", invalid="ignore"):
        used = np.where(error >= 0, np.where(upper > 0, error / upper, np.where(error > 0, np.inf, 0.0)),
                        np.where(lower < 0, error / lower, np.inf))
    used = used[~np.isnan(used)]
    return float(used.max()) if used.size else 0.0


def trajectory_figure(frame: pd.DataFrame, title: str, units: dict | None = None,
                      signals: list[str] | None = None) -> Figure:
    """FMU minus truth against the tolerance tube, one panel per signal.

    The tube is drawn around zero (its bounds minus the reference), so a deviation a million
    times smaller than the signal still shows; samples outside the tube are marked in red. The
    marks and each panel's share of the tube come from every sample; only the drawn lines are
    decimated, so an excursion between drawn samples still shows.

    Parameters
    ----------
    frame : DataFrame
        ``time`` and per signal ``<sig>``, ``<sig>__reference``, ``__lower``, ``__upper``.
    title : str
    units : dict, optional
        {signal: unit} for the axis labels (from the FMU's model description).
    signals : list of str, optional
        The signals to draw (default: every signal with a tube).
    """
    units = units or {}
    signals = signals or tube_signals(frame)
    figure, panels = _panel_grid(len(signals), title)
    time = frame[TIME_COLUMN].to_numpy()
    drawn = slice(None, None, _stride(len(frame)))
    for axes, signal in zip(panels, signals):
        reference = frame[signal + "__reference"].to_numpy(dtype=float)
        error = frame[signal].to_numpy(dtype=float) - reference
        lower = frame[signal + "__lower"].to_numpy(dtype=float) - reference
        upper = frame[signal + "__upper"].to_numpy(dtype=float) - reference
        axes.fill_between(time[drawn], lower[drawn], upper[drawn], color="#9ecae1", alpha=0.6,
                          linewidth=0, label="tolerance tube")
        axes.axhline(0.0, color="#08519c", linewidth=0.6)
        axes.plot(time[drawn], error[drawn], color="#e6550d", linewidth=1, label="FMU − truth")
        outside = np.flatnonzero((error < lower) | (error > upper))
        if outside.size:
            outside = outside[::_stride(outside.size)]
            axes.plot(time[outside], error[outside], "o", color="#cb181d", markersize=2.5,
                      label="outside the tube")
        axes.set_title(f"{signal}: {tube_fraction_text(_used_fraction(error, lower, upper))}", fontsize=9)
        axes.set_ylabel(axis_label(f"{signal} − truth", units.get(signal, "")), fontsize=7)
        axes.tick_params(labelsize=7)
        axes.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3), useOffset=False)
        axes.yaxis.get_offset_text().set_fontsize(7)
        axes.locator_params(nbins=4)  # fewer ticks: labels that do not overlap
        axes.grid(True, linewidth=0.3)
    panels[0].legend(fontsize=6, loc="best")
    return figure


def energy_drift_figure(frames: dict[str, pd.DataFrame], signal: str = "totalEnergy") -> Figure:
    """Total energy relative to its start, E(t) - E(0) [J], of each trajectory: the FMU solid,
    the truth dashed in the same colour."""
    figure = Figure(figsize=(6.5, 2.8), layout="constrained")
    axes = figure.subplots()
    for index, (key, frame) in enumerate(frames.items()):
        time = frame[TIME_COLUMN].to_numpy()
        drawn = slice(None, None, _stride(len(frame)))
        colour = f"C{index % 10}"
        for column, style, label in ((signal, "-", f"{key} (FMU)"), (signal + "__reference", "--", None)):
            energy = frame[column].to_numpy(dtype=float)
            axes.plot(time[drawn], (energy - energy[0])[drawn], style, color=colour, linewidth=1, label=label)
    axes.set_xlabel("time [s]")
    axes.set_ylabel("E(t) − E(0) [J]")
    axes.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3), useOffset=False)
    axes.set_title("solid: FMU, dashed: truth", fontsize=8)
    axes.grid(True, linewidth=0.3)
    axes.legend(fontsize=6, loc="center left", bbox_to_anchor=(1.01, 0.5))
    return figure


def eigenvalue_figure(eigenvalues: Eigenvalues) -> Figure:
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
    return figure


def closed_loop_columns(frame: pd.DataFrame) -> list[str]:
    """The column of each of x, theta1, theta2 and F, any component prefix: the plant's states,
    and the force as the controller commands it (a disturbance is drawn apart, as an event:
    :func:`disturbance_events`), else as the plant receives it."""
    chosen: dict[str, str] = {}
    preferred = (CONTROLLER_FORCE_COLUMN, APPLIED_FORCE_COLUMN)  # in this order; then the plant's columns
    for column in sorted(frame.columns, key=lambda c: (preferred.index(c) if c in preferred else len(preferred),
                                                       not c.startswith("plant."))):
        name = signal_name(column)
        if name in CLOSED_LOOP_SIGNALS and name not in chosen:
            chosen[name] = column
    return [chosen[name] for name in CLOSED_LOOP_SIGNALS if name in chosen]


@dataclass(frozen=True)
class DisturbanceEvent:
    """A stretch of a run in which something besides the controller's command reaches the
    plant's force input: ``start`` and ``end`` [s], the largest |force| [N] and its impulse
    ∫ F dt [N·s]."""

    start: float
    end: float
    peak: float
    impulse: float


def disturbance_events(frame: pd.DataFrame) -> list[DisturbanceEvent]:
    """The disturbances of a closed-loop run (applied minus commanded force, see
    :func:`validation.metrics.disturbance_force`), each contiguous stretch of non-zero samples one
    event; none when the two forces are not both recorded. Found on every sample: decimated for
    drawing, a 1 ms impulse would vanish."""
    disturbance = disturbance_force(frame)
    if disturbance is None:
        return []
    time = np.asarray(frame[TIME_COLUMN], dtype=float)
    active = np.nan_to_num(np.abs(disturbance)) > 1e-12 * max(1.0, float(np.nanmax(np.abs(disturbance))))
    edges = np.flatnonzero(np.diff(np.concatenate([[0], active.astype(np.int8), [0]])))
    step = time[1] - time[0] if len(time) > 1 else 0.0
    events = []
    for first, after in zip(edges[::2], edges[1::2]):
        values = np.nan_to_num(disturbance[first:after])
        events.append(DisturbanceEvent(float(time[first]), float(time[after - 1]) + step,
                                       float(np.abs(values).max()), float(values.sum() * step)))
    return events


def closed_loop_figure(runs: dict[str, pd.DataFrame], title: str, units: dict | None = None) -> Figure:
    """Closed-loop runs of one scenario, the controllers overlaid: a panel per signal of
    :func:`closed_loop_columns` (x, theta1, theta2, F), one line per controller."""
    units = units or {}
    names = [n for n in CLOSED_LOOP_SIGNALS if any(signal_name(c) == n for f in runs.values()
                                                    for c in closed_loop_columns(f))]
    figure, panels = _panel_grid(len(names), title)
    events: dict[tuple[float, float], DisturbanceEvent] = {}
    for controller, frame in runs.items():
        columns = {signal_name(c): c for c in closed_loop_columns(frame)}
        events.update({(e.start, e.impulse): e for e in disturbance_events(frame)})  # the same for every controller
        frame = _decimated(frame)
        for axes, name in zip(panels, names):
            if name in columns:
                axes.plot(frame[TIME_COLUMN], frame[columns[name]], linewidth=1, label=controller)
    for axes, name in zip(panels, names):
        axes.set_title("F_controller (disturbances dashed)" if name == "F" and events else name, fontsize=9)
        for event in events.values():
            axes.axvspan(event.start, event.end, color="#999999", alpha=0.3, linewidth=0)
            axes.axvline(event.start, color="#555555", linestyle="--", linewidth=0.8,
                         gid=f"disturbance-{event.start:g}")
            if name == "F":
                axes.annotate(f"disturbance {event.impulse:.3g} N·s", (event.start, 1.0),
                              xycoords=("data", "axes fraction"), xytext=(3, -3), textcoords="offset points",
                              fontsize=6, va="top")
        axes.set_ylabel(axis_label(name, units.get(name, "")), fontsize=7)
        axes.tick_params(labelsize=7)
        axes.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4), useOffset=False)
        axes.locator_params(nbins=4)
        axes.grid(True, linewidth=0.3)
    panels[0].legend(fontsize=6, loc="best")
    return figure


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


POSITION_SIGNALS = ("xm1", "zm1", "xm2", "zm2", "xm3", "zm3")


def recorded_positions(frame: pd.DataFrame) -> dict[str, str] | None:
    """{"xm1", ..., "zm3": column} when the trajectory records the three masses' positions
    (the FMU's outputs, from its own parameters), else None."""
    columns = {}
    for column in frame.columns:
        name = signal_name(column)
        if name in POSITION_SIGNALS:
            columns.setdefault(name, column)
    return columns if len(columns) == len(POSITION_SIGNALS) else None


def filmstrip_positions(frame: pd.DataFrame, up: int, l1: float = 1.0,
                        l2: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cart and mass positions of every row, each of shape ``(2, rows)`` [m]: the recorded
    ones (xm1 ... zm3) when the frame has them, else :func:`mass_positions` of its x, theta1,
    theta2 with ``up``, ``l1`` and ``l2``."""
    recorded = recorded_positions(frame)
    if recorded is not None:
        return tuple(np.stack([frame[recorded[f"xm{k}"]].to_numpy(dtype=float),
                               frame[recorded[f"zm{k}"]].to_numpy(dtype=float)]) for k in (1, 2, 3))
    columns = filmstrip_columns(frame)
    return mass_positions(frame[columns["x"]], frame[columns["theta1"]], frame[columns["theta2"]], up, l1, l2)


def filmstrip_figure(frame: pd.DataFrame, title: str, up: int, l1: float = 1.0,
                     l2: float = 1.0) -> Figure:
    """Frames of the cart and pendulum at evenly spaced times, in rows of four.

    The geometry is the run's own: the masses' recorded positions (xm1 ... zm3) when the
    trajectory has them, else the kinematics of x, theta1, theta2 with the scenario's link
    lengths. Every frame shares one scale and a window centred on the cart, so the swing reads
    directly across frames; the cart's travel is given in each frame's label.

    Parameters
    ----------
    frame : DataFrame
        A trajectory with ``time`` and the positions or x, theta1, theta2 columns (any
        component prefix).
    title : str
    up : {1, -1}
        See :func:`mass_positions` (used without recorded positions).
    l1, l2 : float
        The scenario's link lengths [m] (used without recorded positions).

    Returns
    -------
    Figure
        To be drawn by :func:`render_all`.
    """
    samples = frame.iloc[np.linspace(0, len(frame) - 1, FILMSTRIP_FRAMES).round().astype(int)]
    cart, m2, m3 = filmstrip_positions(samples, up, l1, l2)
    reach = float(np.max(np.hypot(m3[0] - cart[0], m3[1] - cart[1]).max(initial=0.0))) + 0.2
    reach = max(reach, float(np.max(np.abs(m2[0] - cart[0]), initial=0.0)) + 0.2)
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
    return figure


#: Order of the co-simulation error in the communication step h: inputs held constant over a
#: step (zero-order hold) make the coupling first-order, Jacobi and Gauss-Seidel alike.
EXPECTED_COUPLING_ORDER = 1


def observed_order(steps, errors) -> float:
    """Slope of the least-squares line through (log h, log error): the observed order."""
    return float(np.polyfit(np.log(steps), np.log(errors), 1)[0])


def step_size_figure(study: StepSizeStudy) -> Figure:
    """Co-simulation error against communication step, log-log, one line per coupling order,
    each with its observed order, and a line of the expected order through the first."""
    figure = Figure(figsize=(5.5, 3.8), layout="constrained")
    axes = figure.subplots()
    steps = np.asarray(study.steps, dtype=float)
    for order, errors in study.errors.items():
        axes.loglog(steps, errors, "o-", markersize=4,
                    label=f"{order}: observed order {observed_order(steps, errors):.2f}")
    first = np.asarray(next(iter(study.errors.values())), dtype=float)
    expected = first[-1] * (steps / steps[-1]) ** EXPECTED_COUPLING_ORDER
    axes.loglog(steps, expected, color="#777777", linestyle=":", linewidth=1,
                label=f"expected order {EXPECTED_COUPLING_ORDER} (∝ h)")
    axes.set_xlabel("communication step h [s]")
    axes.set_ylabel("max |state − reference| [SI units]")
    axes.set_title("error against a run at a tenth of the smallest step", fontsize=9)
    axes.grid(True, which="both", linewidth=0.3)
    axes.legend(fontsize=8)
    return figure


@dataclass(frozen=True)
class SweepPoint:
    """One scenario of a sweep: its swept values, facet (plant/controller), verdict, metrics."""

    scenario_id: str
    values: dict
    facet: str
    failing: bool
    metrics: dict


#: Metrics a sweep is drawn for: key in SweepPoint.metrics, label, unit; "failing" is the verdict.
SWEEP_METRICS = (("failing", "verdict (red: fails)", ""), ("settling_time", METRIC_LABELS["settling_time"], "s"),
                 ("final_error", METRIC_LABELS["final_error"], "SI units"),
                 ("peak_force", METRIC_LABELS["peak_force"], "N"), ("tube_fraction", "worst share of the tube", ""))
MAX_SWEEP_PANELS = 12
FAILING_COLOUR = "#cb181d"


def _metric_value(point: SweepPoint, key: str) -> float:
    if key == "failing":
        return 1.0 if point.failing else 0.0
    value = point.metrics.get(key)
    return np.nan if value is None else float(value)


def _mark_failing(axes, x: float, y: float, point: SweepPoint, panel: int) -> None:
    # One text per failing scenario, its gid kept as RenderedFigure.marks: the report can be
    # checked for exactly which scenarios are marked.
    axes.text(x, y, "×", ha="center", va="center", fontsize=9, color=FAILING_COLOUR, fontweight="bold",
              gid=f"failing-{point.scenario_id}-{panel}")


def not_computed_reason(key: str, points: list[SweepPoint]) -> str | None:
    """Why a metric's panel would be empty (no scenario has a value), or None: said in the panel,
    not left as a blank axis."""
    if key == "failing" or any(np.isfinite(_metric_value(p, key)) for p in points):
        return None
    return "not computed: no scenario settled" if key == "settling_time" else "not computed for these scenarios"


def _say_not_computed(axes, reason: str) -> None:
    axes.text(0.5, 0.5, reason, transform=axes.transAxes, ha="center", va="center", fontsize=7, color="#555555",
              gid="not-computed")
    axes.set_xticks([])
    axes.set_yticks([])


def metric_scale(key: str, points: list[SweepPoint]) -> dict:
    """The colour scale of one metric over all ``points`` (every controller of a group, so that
    their heat maps compare by eye): ``vmin``/``vmax``, or a log ``norm`` for values spanning
    more than two decades."""
    if key == "failing":
        return {"vmin": 0, "vmax": 1}
    values = np.array([_metric_value(p, key) for p in points])
    finite = values[np.isfinite(values)]
    if not finite.size:
        return {}
    if finite.min() > 0 and finite.max() > 100 * finite.min():
        return {"norm": matplotlib.colors.LogNorm(finite.min(), finite.max())}
    return {"vmin": float(finite.min()), "vmax": float(finite.max())}


def tick_format() -> matplotlib.ticker.Formatter:
    """Colour-bar and axis tick labels: three significant digits and no offset (an offset such as
    "1e-5" written above the bar collides with its title, and "0.0" on every tick says nothing).
    A new one per axis: a formatter belongs to the axis it is set on."""
    return matplotlib.ticker.StrMethodFormatter("{x:.3g}")


def _heat_map(axes, points: list[SweepPoint], x_name: str, y_name: str, key: str, panel: int,
              x_values: list, y_values: list, units: dict, scale: dict):
    grid = np.full((len(y_values), len(x_values)), np.nan)
    for point in points:
        grid[y_values.index(point.values[y_name]), x_values.index(point.values[x_name])] = _metric_value(point, key)
    colours = (matplotlib.colors.ListedColormap(["#1a7f37", FAILING_COLOUR]) if key == "failing"
               else matplotlib.colormaps["viridis"].copy())
    colours.set_bad("#dddddd")  # no value: the run did not settle, or no such scenario
    mesh = axes.pcolormesh(np.arange(len(x_values) + 1) - 0.5, np.arange(len(y_values) + 1) - 0.5,
                           np.ma.masked_invalid(grid), cmap=colours, **scale)
    for point in points:
        if point.failing:
            _mark_failing(axes, x_values.index(point.values[x_name]), y_values.index(point.values[y_name]),
                          point, panel)
    axes.set_xticks(range(len(x_values)), [f"{v:g}" for v in x_values], fontsize=6, rotation=45)
    axes.set_yticks(range(len(y_values)), [f"{v:g}" for v in y_values], fontsize=6)
    axes.set_xlabel(axis_label(x_name, units.get(x_name, "")), fontsize=7)
    axes.set_ylabel(axis_label(y_name, units.get(y_name, "")), fontsize=7)
    return mesh


def _sweep_lines(axes, points: list[SweepPoint], facets: list[str], name: str, key: str, panel: int) -> None:
    """One swept value: a line per facet of the metric against it; the verdict as pass/fail
    levels; every failing scenario marked in red; a non-negative metric's axis from 0, so a
    0.3 % difference does not fill the panel."""
    for facet in facets:
        members = sorted((p for p in points if p.facet == facet), key=lambda p: p.values[name])
        x = [p.values[name] for p in members]
        y = [_metric_value(p, key) for p in members]
        (line,) = axes.plot(x, y, "-", linewidth=1, label=facet or None)
        axes.scatter(x, y, s=9, zorder=3, color=[FAILING_COLOUR if p.failing else line.get_color() for p in members])
        for p, value in zip(members, y):
            if p.failing:
                _mark_failing(axes, p.values[name], value, p, panel)
    if key == "failing":
        axes.set_yticks([0, 1], ["pass", "fail"])
        axes.set_ylim(-0.3, 1.3)
    else:
        values = np.array([_metric_value(p, key) for p in points])
        if np.isfinite(values).any() and np.nanmin(values) >= 0:
            axes.set_ylim(bottom=0, top=1.1 * np.nanmax(values) or 1.0)
        axes.yaxis.set_major_formatter(tick_format())


def sweep_figure(title: str, points: list[SweepPoint], axes_names: list[str], metrics: list[tuple],
                 units: dict | None = None) -> Figure:
    """A sweep's metrics against its swept values, failing scenarios marked with a cross.

    One swept value: a line per facet (plant and controller) against it, one panel per metric.
    Two: a heat map per metric (a row per facet). More: small multiples of heat maps over the
    first two, one per combination of the others (at most :data:`MAX_SWEEP_PANELS`), coloured by
    the first metric after the verdict. A cell without a value (never settled) is grey; a panel
    without any value says why ("not computed: ..."). Each metric has one colour scale over all
    facets (:func:`metric_scale`), so the controllers of a group compare by eye.

    Parameters
    ----------
    title : str
    points : list of SweepPoint
    axes_names : list of str
        The swept values, each a key of every point's ``values``.
    metrics : list of (key, label, unit)
        From :data:`SWEEP_METRICS`, those the points have.
    units : dict, optional
        {swept value: unit} for the axis labels.
    """
    units = units or {}
    facets = list(dict.fromkeys(p.facet for p in points))
    if len(axes_names) == 1:
        name = axes_names[0]
        figure, panels = _panel_grid(len(metrics), title, share_x=False)
        for panel, (axes, (key, label, unit)) in enumerate(zip(panels, metrics)):
            axes.set_title(axis_label(label, unit), fontsize=8)
            reason = not_computed_reason(key, points)
            if reason:
                _say_not_computed(axes, reason)
                continue
            _sweep_lines(axes, points, facets, name, key, panel)
            axes.set_xlabel(axis_label(name, units.get(name, "")), fontsize=7)
            axes.tick_params(labelsize=7)
            axes.grid(True, linewidth=0.3)
        if any(facets):
            panels[0].legend(fontsize=6)
        return figure
    x_name, y_name = axes_names[:2]
    x_values = sorted({p.values[x_name] for p in points})
    y_values = sorted({p.values[y_name] for p in points})
    if len(axes_names) == 2:
        layout = [(facet, key, label, unit, [p for p in points if p.facet == facet])
                  for facet in facets for key, label, unit in metrics]
    else:
        key, label, unit = next((m for m in metrics if m[0] != "failing"), metrics[0])
        others = axes_names[2:]
        combinations: dict[tuple, list[SweepPoint]] = {}
        for p in points:
            combinations.setdefault((p.facet, *(p.values[o] for o in others)), []).append(p)
        layout = [(", ".join([combination[0], *(f"{o} = {v:g}" for o, v in zip(others, combination[1:]))]
                             ).strip(", "), key, label, unit, members)
                  for combination, members in sorted(combinations.items(), key=lambda item: str(item[0]))]
    shown = layout[:MAX_SWEEP_PANELS]
    figure, panels = _panel_grid(len(shown), title + (f" (first {MAX_SWEEP_PANELS} of {len(layout)} panels)"
                                                      if len(layout) > MAX_SWEEP_PANELS else ""),
                                 share_x=False, panel_height=2.3)
    scales = {key: metric_scale(key, points) for _, key, _, _, _ in shown}  # one per metric, over every facet
    for panel, (axes, (facet, key, label, unit, members)) in enumerate(zip(panels, shown)):
        axes.set_title(f"{facet}: {axis_label(label, unit)}" if facet else axis_label(label, unit), fontsize=8)
        reason = not_computed_reason(key, members)
        if reason:
            _say_not_computed(axes, reason)
            continue
        mesh = _heat_map(axes, members, x_name, y_name, key, panel, x_values, y_values, units, scales[key])
        if key != "failing":
            colourbar = figure.colorbar(mesh, ax=axes, fraction=0.08, pad=0.02, format=tick_format())
            colourbar.ax.tick_params(labelsize=6)
    return figure
