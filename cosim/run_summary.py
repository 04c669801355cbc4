"""What ``dipc simulate`` tells about a finished run: a short summary and an optional plot.

The summary names the final states, the peak magnitude of each input the loop drives, whether
the states settled, the wall time and where the result went. States are the FMU's continuous
states (its ModelStructure derivatives) that were recorded; units come from the model
descriptions.
"""
from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path

from typing import TYPE_CHECKING

import numpy as np

from .config import split_signal
from .master import TIME_COLUMN, CoSimulation, Recording

if TYPE_CHECKING:
    import pandas as pd
from .system_checks import unit_of

#: Settling rule: over the last SETTLING_FRACTION of the run, every state stays within
#: SETTLING_BAND of its range over the run (at least SETTLING_FLOOR in its unit) of its final
#: value: the usual 2 % settling band.
SETTLING_FRACTION = 0.1
SETTLING_BAND = 0.02
SETTLING_FLOOR = 1e-6
PLOT_FORMATS = (".png", ".svg", ".pdf")


@dataclass(frozen=True)
class RunSignals:
    """The recorded states and driven inputs of a run, by column, with their units."""

    states: list[str]
    inputs: list[str]
    units: dict[str, str]
    labels: dict[str, str]  # column -> how to name it: an input fed unmodified by an output is shown as both
    #: A modified input's column (a disturbance or a saturation changes it) -> the recorded output
    #: feeding it: the controller's command, told apart from what the plant receives.
    commands: dict[str, str] = field(default_factory=dict)


def run_signals(cosimulation: CoSimulation, frame: pd.DataFrame | Recording) -> RunSignals:
    """The columns of ``frame`` that are states of a component, and the inputs the loop drives
    into the components with states (the plant's force, not the controller's measurements): as
    applied when a modifier changes them, else the output feeding them."""
    states, units, dynamic = [], {}, set()
    for component in cosimulation.system.components:
        instance = cosimulation.instances[component.name]
        for derivative in instance.model_description.derivatives:
            state = derivative.variable.derivative
            column = f"{component.name}.{state.name}" if state is not None else None
            dynamic.add(component.name)
            if column in frame.columns:
                states.append(column)
                units[column] = unit_of(state)
    driven = [split_signal(c.target) for c in cosimulation.connections]
    driven += [split_signal(c) for c in frame.columns if c != TIME_COLUMN and c not in units]  # modified inputs
    inputs, labels, commands = [], {}, {}
    for component, name in driven:
        if dynamic and component not in dynamic:
            continue
        variable = cosimulation.instances[component].variable(name)
        if variable.causality != "input":
            continue
        target = f"{component}.{name}"
        source = next((c.source for c in cosimulation.connections if c.target == target), None)
        column = target if target in frame.columns else source
        if column in frame.columns and column not in inputs:
            inputs.append(column)
            units.setdefault(column, unit_of(variable))
            labels[column] = target if column == target else f"{target} (= {column})"
            if column == target and source in frame.columns:
                commands[column] = source
                units.setdefault(source, unit_of(variable))
                labels[column] = f"{target} (as applied: {source} with the disturbances)"
    return RunSignals(states, inputs, units, labels, commands)


def settled(frame: pd.DataFrame | Recording, states: list[str]) -> tuple[bool, list[str]]:
    """Whether every state settled (see :data:`SETTLING_BAND`), and those that did not."""
    tail_rows = max(2, int(round(len(frame) * SETTLING_FRACTION)))
    moving = []
    for column in states:
        values = np.asarray(frame[column])
        band = max(SETTLING_BAND * float(np.ptp(values)), SETTLING_FLOOR)
        if np.abs(values[-tail_rows:] - values[-1]).max() > band:
            moving.append(column)
    return not moving, moving


def summary_lines(frame: pd.DataFrame | Recording, signals: RunSignals, wall_seconds: float, result_path: Path) -> list[str]:
    """The lines ``dipc simulate`` prints after a run."""
    def value(column: str, number: float) -> str:
        unit = signals.units.get(column, "")
        return f"{column} = {number:.4g}{' ' + unit if unit else ''}"

    times = np.asarray(frame[TIME_COLUMN])
    lines = [f"simulated t = {times[0]:g} .. {times[-1]:g} s ({len(frame) - 1} steps) in {wall_seconds:.2f} s wall time"]
    if signals.states:
        lines.append("final state: " + ", ".join(value(c, np.asarray(frame[c])[-1]) for c in signals.states))
    def peak(column: str, label: str, unit: str) -> None:
        magnitudes = np.abs(np.asarray(frame[column]))
        if np.isfinite(magnitudes).any():
            at = int(np.nanargmax(magnitudes))
            lines.append(f"peak |{label}| = {magnitudes[at]:.4g}{' ' + unit if unit else ''} at t = {times[at]:.4g} s")

    for column in signals.inputs:
        unit = signals.units.get(column, "")
        if column in signals.commands:  # the command first: a disturbance's peak is not the controller's
            peak(signals.commands[column], signals.commands[column], unit)
        peak(column, signals.labels.get(column, column), unit)
    if signals.states:
        is_settled, moving = settled(frame, signals.states)
        rule = (f"every state within {SETTLING_BAND:.0%} of its range of its final value over the last "
                f"{SETTLING_FRACTION:.0%} of the run")
        lines.append(f"settled: yes ({rule})" if is_settled else f"settled: no, still moving: {', '.join(moving)} "
                     f"(rule: {rule})")
    lines.append(f"result: {result_path} ({len(frame)} rows, {len(frame.columns) - 1} signals)")
    return lines


def run_figure(frame: pd.DataFrame | Recording, signals: RunSignals):
    """The figure of a run: the states (one axis each) and the driven inputs (one axis) against
    time. Each y label is the short signal name and unit (a label as long as the panel is high
    runs into the next one); a longer name (``plant.F (= controller.F)``) goes in the legend."""
    from matplotlib.figure import Figure  # not pyplot: no global figure state

    # A modified input is drawn as its command (the controller's force), the rest of what the
    # plant receives marked as events: a 500 N impulse would otherwise flatten a 14 N force.
    drawn_inputs = [signals.commands.get(column, column) for column in signals.inputs]
    panels = [[column] for column in signals.states] + ([drawn_inputs] if drawn_inputs else [])
    if not panels:
        panels = [[c for c in frame.columns if c != TIME_COLUMN]]
    times = np.asarray(frame[TIME_COLUMN])
    figure = Figure(figsize=(8, 1.6 * len(panels) + 1))
    axes = figure.subplots(len(panels), 1, sharex=True, squeeze=False)
    for axis, columns in zip(axes[:, 0], panels):
        for column in columns:
            unit = signals.units.get(column, "")
            name = signals.labels.get(column, column)
            axis.plot(times, frame[column], label=f"{name} [{unit}]" if unit else name, linewidth=1)
        if len(columns) == 1:
            unit = signals.units.get(columns[0], "")
            axis.set_ylabel(f"{columns[0]} [{unit}]" if unit else columns[0], fontsize="small")
            if signals.labels.get(columns[0], columns[0]) != columns[0]:
                axis.legend(loc="upper right", fontsize="small")
        else:
            axis.set_ylabel("inputs", fontsize="small")
            axis.legend(loc="upper right", fontsize="small")
        axis.grid(True, alpha=0.3)
    for applied, command in signals.commands.items():
        changed = np.nan_to_num(np.abs(np.asarray(frame[applied]) - np.asarray(frame[command]))) > 0
        for start in times[np.flatnonzero(np.diff(np.concatenate([[False], changed])).astype(bool) & changed)]:
            axes[-1, 0].axvline(start, color="grey", linestyle="--", linewidth=0.8)
        if changed.any():
            axes[-1, 0].set_title(f"{command} as commanded; dashed: {applied} changed by a disturbance or saturation",
                                  fontsize="small")
    axes[-1, 0].set_xlabel("time [s]")
    figure.align_ylabels(axes[:, 0])
    figure.tight_layout()
    return figure


def plot_run(frame: pd.DataFrame | Recording, signals: RunSignals, path: Path) -> Path:
    """Draw :func:`run_figure` into ``path`` (.png, .svg or .pdf, by its suffix); return the path."""
    import matplotlib

    from fmu.files import write_atomically

    buffer = io.BytesIO()
    with matplotlib.rc_context({"svg.fonttype": "none"}):  # SVG labels stay text: searchable, selectable
        run_figure(frame, signals).savefig(buffer, format=path.suffix[1:])
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_atomically(path, buffer.getvalue())
