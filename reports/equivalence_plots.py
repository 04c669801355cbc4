"""Small plots of the signals that leave their tube in ``dipc equiv --plots DIR``: one PNG per
failing signal, the side under test (B) against the tube around the reference side (A)."""
from __future__ import annotations

import re
from pathlib import Path
from typing import Sequence

#: Inches; small enough for a CI artefact page, wide enough to see where the signal leaves.
FIGURE_SIZE = (6.0, 3.0)


def plot_file_name(scenario: str, signal: str) -> str:
    """``<scenario>__<signal>.png`` with every character outside [A-Za-z0-9_.+-] as ``_``."""
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", f"{scenario}__{signal}") + ".png"


def write_failing_plots(failing: Sequence, folder: Path) -> list[Path]:
    """One PNG per :class:`validation.model_equivalence.FailingSignal` in ``folder``; their paths."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot

    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for entry in failing:
        figure, axes = pyplot.subplots(figsize=FIGURE_SIZE, layout="constrained")
        axes.fill_between(entry.time, entry.lower, entry.upper, color="tab:blue", alpha=0.25, label="tube around A")
        axes.plot(entry.reference_time, entry.reference, color="tab:blue", linewidth=0.8, label="A")
        axes.plot(entry.time, entry.measured, color="tab:red", linewidth=0.8, label="B")
        outside = (entry.measured > entry.upper) | (entry.measured < entry.lower)
        if outside.any():
            first = entry.time[outside.argmax()]
            axes.axvline(first, color="tab:red", linestyle=":", linewidth=0.8)
            axes.set_title(f"{entry.signal} [{entry.scenario}]: leaves the tube at t = {first:.4g} s", fontsize=9)
        axes.set_xlabel("time [s]")
        axes.legend(fontsize=7, loc="best")
        path = folder / plot_file_name(entry.scenario, entry.signal)
        figure.savefig(path, dpi=100)
        pyplot.close(figure)
        paths.append(path)
    return paths
