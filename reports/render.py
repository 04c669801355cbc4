"""Build the report of a results directory: ``report.html``, ``report.pdf``, ``junit.xml``,
``summary.json``.

Each file is rendered in memory and written atomically (a temporary file in the directory, then
a rename: :func:`fmu.files.write_atomically`), so a reader never sees a partial file.
``summary.json`` is written last: once it is new, so are the others.

The HTML and the PDF come from one Jinja2 template. Both open with the answer (verdict, FMUs,
check matrix, findings, eigenvalues, worst trajectory error, closed-loop metrics), then the
sweeps, the failures and the figures. The HTML ends with every check in an appendix that its
script pages and filters from compact data embedded in the page (so a 10,000-scenario report
stays small and opens at once); the PDF holds every check only with ``pdf="full"``. Figures
are inline SVG in both, so the HTML needs no network and the PDF keeps them as vector graphics.

The cost grows with what is shown: every figure is capped (failing scenarios first), and
passing checks cost one compact table row each.
"""
from __future__ import annotations

import base64
import gzip
import json
import re
from collections.abc import Callable
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

import jinja2
import pandas as pd
import weasyprint
from markupsafe import Markup, escape
from matplotlib.figure import Figure

from fmu.files import write_atomically
from validation.metrics import METRIC_DEFINITIONS, METRIC_LABELS, METRIC_UNITS
from validation.records import CheckRecord, Verdict, fmu_failures

from . import figures
from .findings import derivation_findings
from .junit import junit_xml
from .overview import (check_matrix, eigenvalue_tables, fmu_of, metric_rows, worst_trajectory_errors)
from .results import Eigenvalues, FmuInfo, Results, load_results
from .summary import summary, verdict_counts
from .text import number_text, tolerance_text, value_text

HTML_FILE, PDF_FILE, JUNIT_FILE, SUMMARY_FILE = ("report.html", "report.pdf", "junit.xml",
                                                 "summary.json")
TEMPLATE = "report.html.j2"
PARQUET_SUFFIXES = (".parquet", ".pq")
#: What the PDF holds: the first page, failures, findings and figures; or also every check.
PDF_CONTENTS = ("summary", "full")
#: Figures drawn at most, failing scenarios first (the rest are in the tables and sweeps).
MAX_TRAJECTORY_FIGURES = 6
MAX_CLOSED_LOOP_FIGURES = 4
MAX_FILMSTRIPS = 2
MAX_EIGENVALUE_FIGURES = 4
#: Failing scenarios listed at most, in the PDF and in the HTML (every failing check is in the
#: HTML's appendix, whose verdict filter lists them all).
MAX_PDF_FAILING_SCENARIOS = 100
MAX_HTML_FAILING_SCENARIOS = 300
#: Signals drawn for a passing trajectory (a failing signal is always drawn too).
TRAJECTORY_PANEL_SIGNALS = ("x", "theta1", "theta2", "v", "omega1", "omega2")
VERDICT_ORDER = {Verdict.ERROR: 0, Verdict.FAIL: 1, Verdict.PASS: 2}


@dataclass(frozen=True)
class ReportFigure:
    """One figure of the report, or the reason it could not be drawn: ``figure`` as built, then
    ``image`` once drawn (:func:`_drawn`)."""

    title: str
    figure: Figure | None = None
    problem: str = ""
    note: str = ""
    image: figures.RenderedFigure | None = None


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
    environment.filters["number"] = lambda value, digits=3: "—" if value is None else number_text(value, digits)
    environment.filters["fraction"] = figures.tube_fraction_text
    environment.filters["breakable"] = breakable
    return environment


#: Characters after which a name may be wrapped: a narrow column then breaks it between its
#: parts (``F_dt_line.`` / ``momentum``), never inside a word.
_BREAK_AFTER = re.compile(r"([._/:,=*+\]])")


def breakable(text: str) -> Markup:
    """``text`` escaped, with a line-break opportunity (``<wbr>``) after each separator."""
    return Markup(_BREAK_AFTER.sub(r"\1<wbr>", str(escape(text))))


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


def _by_trajectory(records: list[CheckRecord]) -> dict[str, list[CheckRecord]]:
    grouped: dict[str, list[CheckRecord]] = {}
    for record in records:
        key = record.extra.get("trajectory")
        if record.fmu_check and isinstance(key, str):
            grouped.setdefault(key, []).append(record)
    return grouped


def _note(group: list[CheckRecord]) -> str:
    """``"n checks: ... (failing elements)"`` of the records of one trajectory."""
    counts = ", ".join(f"{n} {verdict}" for verdict, n in verdict_counts(group).items() if n)
    failing = [r.element for r in group if r.verdict is not Verdict.PASS]
    return f"{len(group)} checks: {counts}" + (f" ({', '.join(failing)})" if failing else "")


def _failing_first(keys: list[str], failing: set[str]) -> list[str]:
    return sorted(keys, key=lambda key: key not in failing)


def _units_of(records: list[CheckRecord], fmus: dict[str, FmuInfo]) -> dict:
    info = fmus.get(str(records[0].extra.get("fmu", ""))) if records else None
    return info.units if info else {}


def _energy_note(key: str, record: CheckRecord) -> str:
    """``"<key>: drift 2.4e-09 J, bound 8.1e-07 J"`` from a trajectory's energy check."""
    bound = record.tolerance.get("bound") if isinstance(record.tolerance, dict) else None
    return (f"{key}: drift {value_text(record.measured)} J"
            + (f", bound {number_text(bound, 2)} J" if bound is not None else ""))


def _trajectory_figures(results: Results, fmus: dict[str, FmuInfo]) -> tuple[list, list, dict]:
    """FMU-minus-truth plots (failing trajectories first, at most MAX_TRAJECTORY_FIGURES), the
    energy-drift plots of those, and the frames read."""
    grouped = _by_trajectory(results.records)
    failing = {key for key, group in grouped.items() if any(r.verdict is not Verdict.PASS for r in group)}
    energy_checks = {(str(r.extra.get("fmu")), r.scenario): r for r in results.records if r.stage == "fmu:energy"}
    plotted, energy, frames = [], [], {}
    for key in _failing_first(list(results.trajectories), failing)[:MAX_TRAJECTORY_FIGURES]:
        path = results.trajectories[key]
        frame, problem = _read_table(path, f"trajectory {key}")
        signals = figures.tube_signals(frame) if frame is not None else []
        if frame is not None and not signals:
            frame, problem = None, (f"trajectory {key}: {path} has no signal with __reference, "
                                    "__lower and __upper columns")
        if frame is None:
            plotted.append(ReportFigure(key, problem=problem))
            continue
        frames[key] = frame
        group = grouped.get(key, [])
        failing_signals = {r.element for r in group if r.verdict is not Verdict.PASS}
        drawn = [s for s in signals if s in TRAJECTORY_PANEL_SIGNALS or s in failing_signals] or signals
        units = _units_of(group, fmus)
        plotted.append(ReportFigure(key, figures.trajectory_figure(frame, key, units, drawn),
                                    note=_note(group) if group else ""))
    # Energy is conserved without inputs only: the drift of the runs with an energy check
    # (those the check found free of inputs), all in one figure.
    checked = {}
    for key, frame in frames.items():
        first = grouped.get(key, [None])[0]
        check = first and energy_checks.get((str(first.extra.get("fmu")), first.scenario))
        if check is not None and "totalEnergy" in frame:
            checked[key] = (frame, check)
    if checked:
        energy.append(ReportFigure("energy drift", figures.energy_drift_figure(
            {key: frame for key, (frame, _) in checked.items()}),
            note="; ".join(_energy_note(key, check) for key, (_, check) in checked.items())))
    return plotted, energy, frames


def _closed_loop_sets(results: Results) -> list[tuple[str, dict[str, str], bool]]:
    """Closed-loop runs grouped by scenario, the controllers of each together: [(title,
    {controller: run label}, failing)], failing scenarios first."""
    rows = {row["label"]: row for row in results.scenarios}
    sets: dict[tuple, dict] = {}
    for label in results.closed_loop_runs:
        row = rows.get(label)
        if row is None:  # results of dipc validate: no scenario table, one set of runs
            sets.setdefault(("runs",), {"title": "closed-loop runs", "runs": {}, "failing": False})["runs"][label] = label
            continue
        key = (row["group"], row.get("plant"), tuple(sorted(row["values"].items())))
        values = ", ".join(f"{name}={value:g}" for name, value in sorted(row["values"].items())
                           if name in results.axes.get(row["group"], []))
        entry = sets.setdefault(key, {"title": "/".join(filter(None, (row["group"], row.get("plant"), values))),
                                      "runs": {}, "failing": False})
        entry["runs"][row.get("controller") or "no controller"] = label
        entry["failing"] |= row["verdict"] != Verdict.PASS.value
    ordered = sorted(sets.values(), key=lambda entry: not entry["failing"])
    return [(entry["title"], entry["runs"], entry["failing"]) for entry in ordered]


def _filmstrip(frame: pd.DataFrame, title: str, parameters: dict, source: str) -> ReportFigure | None:
    if figures.recorded_positions(frame) is None and figures.filmstrip_columns(frame) is None:
        return None
    return ReportFigure(title, figures.filmstrip_figure(
        frame, title, figures.configuration_up(source), parameters.get("l1", 1.0), parameters.get("l2", 1.0)))


def _plant_units(fmus: dict[str, FmuInfo]) -> dict:
    """The units of the first FMU that has the plant's variables (the plants share theirs)."""
    return next((info.units for info in fmus.values() if "theta1" in info.units), {})


def _closed_loop_figures(results: Results, fmus: dict[str, FmuInfo]) -> tuple[list, list]:
    """Overlays of the controllers per scenario (failing first, capped) and filmstrips."""
    rows = {row["label"]: row for row in results.scenarios}
    units = _plant_units(fmus)
    overlays, filmstrips = [], []
    for title, runs, failing in _closed_loop_sets(results)[:MAX_CLOSED_LOOP_FIGURES]:
        frames, problems = {}, []
        for controller, label in runs.items():
            path = results.closed_loop_runs[label]
            frame, problem = _read_table(path, f"closed-loop run {label}")
            if frame is not None and not figures.closed_loop_columns(frame):
                frame, problem = None, (f"closed-loop run {label}: {path} has none of the "
                                        f"signals {', '.join(figures.CLOSED_LOOP_SIGNALS)}")
            if frame is None:
                problems.append(problem)
                continue
            frames[controller] = frame
            if len(filmstrips) < MAX_FILMSTRIPS:
                strip = _filmstrip(frame, label, rows.get(label, {}).get("parameters", {}), f"{label} {path}")
                if strip is not None:
                    filmstrips.append(strip)
        if frames:
            overlays.append(ReportFigure(title, figures.closed_loop_figure(frames, title, units),
                                         problem="; ".join(problems), note="fails" if failing else ""))
        else:
            overlays.append(ReportFigure(title, problem="; ".join(problems)))
    return overlays, filmstrips


def _loop_eigenvalues(results: Results) -> list[Eigenvalues]:
    """The closed loops' eigenvalues shown: one per group and controller (its first scenario),
    at most MAX_EIGENVALUE_FIGURES."""
    controller_of = {row["label"]: (row["group"], row.get("controller")) for row in results.scenarios}
    chosen, seen = [], set()
    for eigenvalues in results.eigenvalues:
        key = controller_of.get(eigenvalues.label, eigenvalues.label)
        if key not in seen:
            seen.add(key)
            chosen.append(eigenvalues)
    return chosen[:MAX_EIGENVALUE_FIGURES]


def _eigenvalue_text(value: complex | None) -> str:
    return "—" if value is None else f"{value.real + 0.0:.4f}{value.imag + 0.0:+.4f}j"


def _loop_eigenvalue_table(eigenvalues: Eigenvalues) -> dict:
    """Open- and closed-loop eigenvalues side by side, for the first page."""
    count = max(len(eigenvalues.open_loop), len(eigenvalues.closed_loop))
    padded = [list(values) + [None] * (count - len(values)) for values in (eigenvalues.open_loop,
                                                                             eigenvalues.closed_loop)]
    return {"label": eigenvalues.label,
            "pairs": [(_eigenvalue_text(a), _eigenvalue_text(b)) for a, b in zip(*padded)]}


def _tube_fractions(records: list[CheckRecord]) -> dict[str, float]:
    """{campaign scenario: the largest share of its tube a trajectory signal uses}."""
    worst: dict[str, float] = {}
    for record in records:
        if record.stage == "fmu:trajectory" and isinstance(record.measured, (int, float)) \
                and isinstance(record.tolerance, dict) and record.tolerance.get("half_height"):
            label = record.extra.get("campaign_scenario", record.scenario)
            worst[label] = max(worst.get(label, 0.0), record.measured / record.tolerance["half_height"])
    return worst


def _is_grid(rows: list[dict], names: list[str]) -> bool:
    """Whether the scenarios' values of ``names`` form a full cross product (a sweep)."""
    combinations = {tuple(row["values"].get(name) for name in names) for row in rows}
    size = 1
    for name in names:
        size *= len({row["values"].get(name) for row in rows})
    return len(combinations) == size


def _sweep_figures(results: Results, fmus: dict[str, FmuInfo]) -> list[ReportFigure]:
    """One figure per scenario group whose values vary: its metrics against them."""
    fractions = _tube_fractions(results.records)
    units = _plant_units(fmus)
    by_group: dict[str, list[dict]] = {}
    for row in results.scenarios:
        by_group.setdefault(row["group"], []).append(row)
    plotted = []
    for group, rows in by_group.items():
        varying = results.axes.get(group, [])
        numeric = [name for name in varying if name not in ("plant", "controller")]
        if not numeric or not _is_grid(rows, numeric):
            continue  # nothing swept, or explicit cases: no axes to plot against
        points = [figures.SweepPoint(
            row["id"], {name: row["values"].get(name, float("nan")) for name in numeric},
            " / ".join(str(row[name]) for name in ("plant", "controller") if name in varying and row.get(name)),
            row["verdict"] != Verdict.PASS.value,
            {**row.get("metrics", {}), **({"tube_fraction": fractions[row["label"]]}
                                          if row["label"] in fractions else {})})
            for row in rows]
        available = [m for m in figures.SWEEP_METRICS
                     if m[0] == "failing" or any(m[0] in point.metrics for point in points)]
        failing = sum(point.failing for point in points)
        plotted.append(ReportFigure(
            group, figures.sweep_figure(f"{group}: {len(points)} scenarios, {failing} failing", points,
                                               numeric, available, {name: units.get(name.removesuffix("(0)"), "")
                                                                    for name in numeric}),
            note=f"swept: {', '.join(numeric)}; × marks a failing scenario"))
    return plotted


def _failing_scenarios(records: list[CheckRecord], fmus: dict[str, FmuInfo]) -> list[dict]:
    """The failing FMU checks grouped by FMU and scenario: [{fmu, scenario, checks}], each
    check kind once with its failing elements and its first message (the appendix has all)."""
    grouped: dict[tuple[str, str], dict[tuple, list[CheckRecord]]] = {}
    for record in sorted(fmu_failures(records), key=lambda r: VERDICT_ORDER[r.verdict]):
        grouped.setdefault((fmu_of(record, fmus), record.scenario), {}).setdefault(
            (record.verdict.value, record.stage), []).append(record)
    return [{"fmu": fmu, "scenario": scenario,
             "checks": [{"verdict": verdict, "stage": stage, "elements": ", ".join(r.element for r in group),
                         "message": group[0].message} for (verdict, stage), group in kinds.items()]}
            for (fmu, scenario), kinds in grouped.items()]


def _appendix_data(records: list[CheckRecord], fmus: dict[str, FmuInfo]) -> str:
    """Every check for the HTML appendix, failures first, as compact JSON: repeated texts
    (stage, element, scenario, FMU, tolerance) once in ``strings``, rows of indices; gzipped
    and base64-encoded (a fifth of the size: a 10,000-scenario page stays small and parses at
    once; the page's script inflates it with the browser's DecompressionStream)."""
    strings: dict[str, int] = {}

    def index(text: str) -> int:
        return strings.setdefault(text, len(strings))

    rows = []
    for record in sorted(records, key=lambda r: VERDICT_ORDER[r.verdict]):
        # A passing check's message only repeats its values; a failure's says what went wrong.
        message = record.message if record.verdict is not Verdict.PASS else ""
        rows.append([index(record.verdict.value), index(record.stage), index(record.element),
                     index(record.scenario), index(fmu_of(record, fmus) if record.fmu_check else "derivation"),
                     value_text(record.expected), value_text(record.measured),
                     index(tolerance_text(record.tolerance)), message])
    data = json.dumps({"strings": list(strings), "rows": rows}, ensure_ascii=False, separators=(",", ":"))
    # mtime 0: the same checks give the same bytes (a reproducible report)
    return base64.b64encode(gzip.compress(data.encode("utf-8"), compresslevel=6, mtime=0)).decode("ascii")


def _campaign_name(results: Results) -> str:
    if results.campaign_name:
        return results.campaign_name
    if results.campaign_file:
        return Path(results.campaign_file).stem
    return "dipc validate"


#: Eigenvalue tables (one per parameter set) on the first screen; the others fold into a section
#: below the sweeps, which would otherwise start screens down.
FIRST_SCREEN_EIGENVALUE_TABLES = 2
#: The context entries holding figures: a list of ReportFigure each, or one (step_size_figure).
FIGURE_ENTRIES = ("sweep_figures", "trajectory_figures", "energy_figures", "eigenvalue_figures",
                  "closed_loop_figures", "filmstrips", "step_size_figure")


def _drawn(context: dict) -> dict:
    """``context`` with every figure drawn (:func:`reports.figures.render_all`, all at once so
    that they can share the worker processes) and the built matplotlib figures let go."""
    entries = {name: context[name] if isinstance(context[name], list) else [context[name]]
               for name in FIGURE_ENTRIES if context.get(name) is not None}
    pending = [item for items in entries.values() for item in items if item.figure is not None]
    images = dict(zip(map(id, pending), figures.render_all([item.figure for item in pending])))
    drawn = {name: [replace(item, figure=None, image=images.get(id(item), item.image)) for item in items]
             for name, items in entries.items()}
    return {**context, **{name: items if isinstance(context[name], list) else items[0]
                          for name, items in drawn.items()}}


def _context(results: Results, report_summary: dict, fmus: dict[str, FmuInfo]) -> dict:
    trajectory_figures, energy_figures, _ = _trajectory_figures(results, fmus)
    closed_loop_figures, filmstrips = _closed_loop_figures(results, fmus)
    study = results.step_size_study
    checked = {str(r.extra.get("fmu")) for r in results.records if r.fmu_check}
    eigen_tables = eigenvalue_tables(results.records, fmus)
    loop = _loop_eigenvalues(results)
    return _drawn({
        "summary": report_summary,
        "campaign": _campaign_name(results),
        "fmus": [(info, info.path in checked) for info in fmus.values()],
        "matrix": check_matrix(results.records, fmus),
        "findings": derivation_findings(results.records),
        "eigenvalue_tables_shown": eigen_tables[:FIRST_SCREEN_EIGENVALUE_TABLES],
        "eigenvalue_tables_folded": eigen_tables[FIRST_SCREEN_EIGENVALUE_TABLES:],
        "trajectory_errors": worst_trajectory_errors(results.records, fmus),
        "metric_rows": metric_rows(results.scenarios),
        "metric_columns": [{"key": key, "label": METRIC_LABELS[key], "unit": unit,
                            "definition": METRIC_DEFINITIONS[key]} for key, unit in METRIC_UNITS.items()],
        "failing_scenarios": _failing_scenarios(results.records, fmus),
        "max_pdf_failing": MAX_PDF_FAILING_SCENARIOS,
        "max_html_failing": MAX_HTML_FAILING_SCENARIOS,
        "sweep_figures": _sweep_figures(results, fmus),
        "trajectory_figures": trajectory_figures,
        "trajectory_count": len(results.trajectories),
        "energy_figures": energy_figures,
        "eigenvalue_figures": [ReportFigure(e.label, figures.eigenvalue_figure(e)) for e in loop],
        "loop_eigenvalues": [_loop_eigenvalue_table(e) for e in loop[:1 if eigen_tables else 2]],
        "closed_loop_figures": closed_loop_figures,
        "filmstrips": filmstrips,
        "step_size_figure": (ReportFigure("step size", figures.step_size_figure(study))
                             if study else None),
        "records": results.records,
        "total": len(results.records),
        "verdicts": [v.value for v in Verdict],
        "stages": list(dict.fromkeys(r.stage for r in results.records)),
        "provenance": results.provenance,
        "campaign_file": results.campaign_file,
        "results_file": str(results.results_file),
        "css": Markup(_template_file("report.css")),
        "script": Markup(_template_file("appendix.js")),
    })


def build_report(directory: Path | str, pdf: str = "summary",
                 progress: Callable[[str], None] | None = None) -> ReportFiles:
    """Write the report files of a results directory into it.

    Parameters
    ----------
    directory : Path or str
        A results directory written by ``dipc validate`` or ``dipc campaign``.
    pdf : {"summary", "full"}
        What the PDF holds: the first page, the failures, the findings and the figures; with
        ``"full"`` also every check.
    progress : callable, optional
        Told (one line each) when a stage that takes seconds begins: drawing the figures,
        writing the PDF.

    Returns
    -------
    ReportFiles

    Raises
    ------
    reports.results.ResultsError
        When ``results.json`` is missing or malformed.
    ValueError
        For an unknown ``pdf``.
    """
    if pdf not in PDF_CONTENTS:
        raise ValueError(f"pdf must be one of {', '.join(PDF_CONTENTS)}, got {pdf!r}")
    results = load_results(directory)
    directory = results.directory
    names = {"html": HTML_FILE, "pdf": PDF_FILE, "junit": JUNIT_FILE, "summary": SUMMARY_FILE}
    fmus = results.fmus()
    report_summary = summary(results.records, names, fmus)
    tell = progress or (lambda line: None)
    tell(f"reading {results.results_file.name} and drawing the figures")
    context = _context(results, report_summary, fmus)
    template = _environment().get_template(TEMPLATE)
    # The PDF takes most of the time (WeasyPrint): HTML and JUnit are there to read before it,
    # and the summary comes last (see the module docstring).
    write_atomically(directory / HTML_FILE, template.render(
        context, interactive=True, full_table=False, appendix=_appendix_data(results.records, fmus)))
    write_atomically(directory / JUNIT_FILE, junit_xml(results.records, fmus))
    printable = template.render(context, interactive=False, full_table=pdf == "full", appendix="")
    tell(f"{HTML_FILE} and {JUNIT_FILE} written; writing {PDF_FILE}")
    write_atomically(directory / PDF_FILE, weasyprint.HTML(string=printable, base_url=str(directory)).write_pdf())
    write_atomically(directory / SUMMARY_FILE, json.dumps(report_summary, indent=2) + "\n")
    return ReportFiles(report_summary["verdict"],
                       *(directory / names[kind] for kind in ("html", "pdf", "junit", "summary")))
