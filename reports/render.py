"""Build the report of a results directory: ``report.html``, ``report.pdf``, ``junit.xml``,
``summary.json``.

Each file is rendered in memory and written atomically (a temporary file in the directory, then
a rename: :func:`fmu.files.write_atomically`), so a reader never sees a partial file.
``summary.json`` is written last: once it is new, so are the others.

The HTML and the PDF come from one Jinja2 template: the HTML variant carries the table filters
(inline JavaScript), the PDF variant does not. Figures are inline SVG in both, so the HTML
needs no network and the PDF keeps them as vector graphics.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import jinja2
import pandas as pd
import weasyprint
from markupsafe import Markup

from fmu.files import write_atomically
from validation.records import CheckRecord, Verdict, fmu_failures

from . import figures
from .junit import junit_xml
from .results import Results, load_results
from .text import tolerance_text, value_text
from .summary import derivation_records, stage_counts, summary, verdict_counts

HTML_FILE, PDF_FILE, JUNIT_FILE, SUMMARY_FILE = ("report.html", "report.pdf", "junit.xml",
                                                 "summary.json")
TEMPLATE = "report.html.j2"
PARQUET_SUFFIXES = (".parquet", ".pq")


@dataclass(frozen=True)
class ReportFigure:
    """One figure of the report, or the reason it could not be drawn."""

    title: str
    svg: Markup | None = None
    problem: str = ""
    note: str = ""


@dataclass(frozen=True)
class ReportFiles:
    """Paths of the files ``build_report`` wrote, and the overall verdict."""

    verdict: str
    html: Path
    pdf: Path
    junit: Path
    summary: Path


def _template_file(name: str) -> str:
    return resources.files("reports").joinpath("templates", name).read_text(encoding="utf-8")


def _environment() -> jinja2.Environment:
    environment = jinja2.Environment(
        loader=jinja2.PackageLoader("reports", "templates"), autoescape=True,
        undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)
    environment.filters["value"] = value_text
    environment.filters["tolerance"] = tolerance_text
    return environment


def _read_table(path: Path, what: str) -> tuple[pd.DataFrame | None, str]:
    """The CSV (or Parquet) table and an empty problem, or None and why it cannot be plotted."""
    try:
        frame = pd.read_parquet(path) if path.suffix in PARQUET_SUFFIXES else pd.read_csv(path)
    except FileNotFoundError:
        return None, f"{what}: {path} not found"
    except (OSError, ValueError) as error:  # pandas' parser errors derive from ValueError
        return None, f"{what}: {path} unreadable ({error})"
    if figures.TIME_COLUMN not in frame.columns:
        return None, f"{what}: {path} has no {figures.TIME_COLUMN!r} column"
    return frame, ""


def _trajectory_notes(records: list[CheckRecord]) -> dict[str, str]:
    """{trajectory key: "n checks: ... (failing elements)"} from the records that name it."""
    by_trajectory: dict[str, list[CheckRecord]] = {}
    for record in records:
        key = record.extra.get("trajectory")
        if record.fmu_check and isinstance(key, str):
            by_trajectory.setdefault(key, []).append(record)
    notes = {}
    for key, group in by_trajectory.items():
        counts = ", ".join(f"{n} {verdict}" for verdict, n in verdict_counts(group).items() if n)
        failing = [r.element for r in group if r.verdict is not Verdict.PASS]
        notes[key] = (f"{len(group)} checks: {counts}"
                      + (f" ({', '.join(failing)})" if failing else ""))
    return notes


def _trajectory_figures(results: Results) -> tuple[list[ReportFigure], dict[str, pd.DataFrame]]:
    """Tube plots, and the frames read (the filmstrip may draw from them)."""
    notes = _trajectory_notes(results.records)
    plotted, frames = [], {}
    for key, path in results.trajectories.items():
        frame, problem = _read_table(path, f"trajectory {key}")
        if frame is not None and not figures.tube_signals(frame):
            frame, problem = None, (f"trajectory {key}: {path} has no signal with __reference, "
                                    "__lower and __upper columns")
        if frame is None:
            plotted.append(ReportFigure(key, problem=problem))
            continue
        frames[key] = frame
        plotted.append(ReportFigure(key, Markup(figures.trajectory_figure(frame, key)),
                                    note=notes.get(key, "")))
    return plotted, frames


def _closed_loop_figures(results: Results, l1: float,
                         l2: float) -> tuple[list[ReportFigure], list[ReportFigure]]:
    """One figure per closed-loop run, and the filmstrip of each run that has the coordinates."""
    runs, filmstrips = [], []
    for label, path in results.closed_loop_runs.items():
        frame, problem = _read_table(path, f"closed-loop run {label}")
        if frame is not None and not figures.closed_loop_columns(frame):
            frame, problem = None, (f"closed-loop run {label}: {path} has none of the "
                                    f"signals {', '.join(figures.CLOSED_LOOP_SIGNALS)}")
        if frame is None:
            runs.append(ReportFigure(label, problem=problem))
            continue
        runs.append(ReportFigure(label, Markup(figures.closed_loop_figure(frame, label))))
        if figures.filmstrip_columns(frame):
            up = figures.configuration_up(f"{label} {path}")
            filmstrips.append(ReportFigure(label, Markup(
                figures.filmstrip_figure(frame, label, up, l1, l2))))
    return runs, filmstrips


def _first_trajectory_filmstrip(frames: dict[str, pd.DataFrame], l1: float,
                                l2: float) -> list[ReportFigure]:
    for key, frame in frames.items():
        if figures.filmstrip_columns(frame):
            return [ReportFigure(key, Markup(figures.filmstrip_figure(
                frame, f"{key} (FMU)", figures.configuration_up(key), l1, l2)))]
    return []


def _record_row(record: CheckRecord) -> dict:
    return {"record": record, "kind": "FMU check" if record.fmu_check else "derivation"}


def _context(results: Results, report_summary: dict, l1: float, l2: float) -> dict:
    trajectory_figures, frames = _trajectory_figures(results)
    closed_loop_runs, filmstrips = _closed_loop_figures(results, l1, l2)
    if not filmstrips:
        filmstrips = _first_trajectory_filmstrip(frames, l1, l2)
    findings = derivation_records(results.records)
    study = results.step_size_study
    return {
        "summary": report_summary,
        "records": [_record_row(r) for r in results.records],
        "total": len(results.records),
        "by_verdict": verdict_counts(results.records),
        "stages": list(dict.fromkeys(r.stage for r in results.records)),
        "verdicts": [v.value for v in Verdict],
        "fmu_failures": fmu_failures(results.records),
        "findings_by_stage": stage_counts(findings),
        "disagreements": [r for r in findings if r.verdict is not Verdict.PASS],
        "trajectory_figures": trajectory_figures,
        "eigenvalue_figures": [ReportFigure(e.label, Markup(figures.eigenvalue_figure(e)))
                               for e in results.eigenvalues],
        "closed_loop_figures": closed_loop_runs,
        "filmstrips": filmstrips,
        "lengths": (l1, l2),
        "step_size_figure": (ReportFigure("step size", Markup(figures.step_size_figure(study)))
                             if study else None),
        "provenance": results.provenance,
        "campaign_file": results.campaign_file,
        "results_file": str(results.results_file),
        "css": Markup(_template_file("report.css")),
        "script": Markup(_template_file("filters.js")),
    }


def build_report(directory: Path | str, l1: float = 1.0, l2: float = 1.0) -> ReportFiles:
    """Write the report files of a results directory into it.

    Parameters
    ----------
    directory : Path or str
        A results directory written by ``dipc validate``.
    l1, l2 : float
        Link lengths [m] for the filmstrip.

    Returns
    -------
    ReportFiles

    Raises
    ------
    reports.results.ResultsError
        When ``results.json`` is missing or malformed.
    """
    results = load_results(directory)
    directory = results.directory
    names = {"html": HTML_FILE, "pdf": PDF_FILE, "junit": JUNIT_FILE, "summary": SUMMARY_FILE}
    fmus = results.fmus()
    report_summary = summary(results.records, names, fmus)
    context = _context(results, report_summary, l1, l2)
    template = _environment().get_template(TEMPLATE)
    # The PDF takes most of the time (WeasyPrint): HTML and JUnit are there to read before it,
    # and the summary comes last (see the module docstring).
    write_atomically(directory / HTML_FILE, template.render(context, interactive=True))
    write_atomically(directory / JUNIT_FILE, junit_xml(results.records, fmus))
    write_atomically(directory / PDF_FILE, weasyprint.HTML(string=template.render(context, interactive=False),
                                                           base_url=str(directory)).write_pdf())
    write_atomically(directory / SUMMARY_FILE, json.dumps(report_summary, indent=2) + "\n")
    return ReportFiles(report_summary["verdict"],
                       *(directory / names[kind] for kind in ("html", "pdf", "junit", "summary")))
