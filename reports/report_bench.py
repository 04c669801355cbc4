"""Benchmark of the report at campaign scale: ``python -m reports.report_bench --out DIR``.

Figures, all measured in one run on this machine (ratios, not absolute times, are the targets):

- a 1,000-scenario closed-loop sweep (suite plant with the Python LQR controller, 10 x 10 x 10
  over m2, l2 and theta1(0); 10 s at 10 ms) runs on 2 local workers, with the runner's resident
  memory sampled as scenarios finish (target: flat, the last quarter's peak within
  :data:`MEMORY_GROWTH_TARGET` of the first quarter's);
- writing its report (report.html, report.pdf, junit.xml, summary.json) takes less wall time
  than running the campaign did (target ratio < 1); report.html <= 10 MB; report.pdf <= 40
  pages;
- the same sweep on a Dask ``LocalCluster`` (2 worker processes, ``--scheduler``) gives the same
  records as the local pool;
- a 10,000-scenario results directory (the sweep's stored scenarios, each repeated ten times
  as another value of a fourth swept value, ``copy``) makes a report whose cost is compared with
  the 1,000-scenario one, and whose report.html opens in headless Chromium (``--dump-dom``, the
  page's script run to the end) in under 3 s, against an empty page as the browser's own floor,
  with the time the appendix is drawn read inside the page;
- the demo campaign (validation/campaigns/default.toml) gives a PDF of at most 15 pages, and
  its report takes at most 3 s and 0.2x the demo campaign's run (the median of 3 reports,
  printed with min and max).

Writes ``DIR/report.json`` and ``DIR/report.txt``.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import psutil

from cosim.bench import spread, spread_text
from cosim.controllers import build_controllers, find_plant_fmu
from fmu.files import write_figures
from validation.campaign import aggregation
from validation.campaign.expansion import load_campaign
from validation.campaign.runner import run_campaign
from validation.campaign.storage import LOG_FILE, load_stored
from validation.record_table import RecordTableWriter, read_record_table

from .render import build_report

REPOSITORY = Path(__file__).resolve().parents[1]
DEMO_CAMPAIGN = REPOSITORY / "validation" / "campaigns" / "default.toml"
HTML_LIMIT_BYTES = 10 * 2 ** 20
PDF_PAGE_LIMIT, DEMO_PDF_PAGE_LIMIT = 40, 15
OPEN_LIMIT_SECONDS = 3.0
MEMORY_GROWTH_TARGET = 1.25
COPIES = 10  # 1,000 scenarios x 10 = the 10,000-scenario report
#: The demo's report: wall time target [s] and ratio to the demo campaign's run, both judged
#: on the median of the repeats.
DEMO_REPORT_SECONDS, DEMO_REPORT_OVER_CAMPAIGN, DEMO_REPORT_REPEATS = 3.0, 0.2, 3
MEMORY_SAMPLE_SECONDS = 0.2

SWEEP = """
[campaign]
name = "report-bench"

[plants.inverted]
fmu = "{plant}"
configuration = "inverted"

[controllers.lqr]
fmu = "{controller}"

[[scenarios]]
name = "sweep"
checks = ["closed_loop"]
plants = ["inverted"]
controllers = ["lqr"]
stop_time = 10.0
step_size = 0.01
parameters = {{ m2 = {m2}, l2 = {l2} }}
initial = {{ theta1 = {theta1} }}
"""


def _grid(low: float, high: float, count: int) -> list[float]:
    return [round(low + (high - low) * k / (count - 1), 6) for k in range(count)]


def sweep_campaign(folder: Path, plant: Path, controller: Path, side: int) -> Path:
    """The ``side``^3-scenario sweep; from about 0.3 rad the LQR no longer catches the pendulum."""
    path = folder / "sweep.toml"
    path.write_text(SWEEP.format(plant=plant, controller=controller, m2=_grid(0.5, 2.0, side),
                                 l2=_grid(0.6, 1.4, side), theta1=_grid(0.02, 0.4, side)))
    return path


def _pdf_pages(pdf: Path) -> int:
    info = subprocess.run(["pdfinfo", str(pdf)], capture_output=True, text=True, check=True).stdout
    return int(next(line.split()[1] for line in info.splitlines() if line.startswith("Pages:")))


def run_with_memory(campaign, out: Path, **options) -> dict:
    """Run the campaign, sampling this process's resident memory against scenarios finished."""
    process, samples, done = psutil.Process(), [], threading.Event()

    def sample() -> None:
        log = out / LOG_FILE
        while not done.is_set():
            finished = sum(1 for _ in log.open()) if log.exists() else 0
            samples.append((finished, process.memory_info().rss))
            done.wait(MEMORY_SAMPLE_SECONDS)

    out.mkdir(parents=True, exist_ok=True)
    sampler = threading.Thread(target=sample, daemon=True)
    started = time.perf_counter()
    sampler.start()
    run = run_campaign(campaign, out, progress=False, **options)
    seconds = time.perf_counter() - started
    done.set()
    sampler.join()
    total = len(campaign.scenarios)
    # While scenarios finish: the aggregation after the last one reads them all back (streaming,
    # its own cost) and is not the runner's holding on to finished scenarios.
    first = [rss for finished, rss in samples if 0 < finished <= total / 4] or [samples[0][1]]
    last = [rss for finished, rss in samples if 3 * total / 4 < finished < total] or [samples[-1][1]]
    return {"seconds": seconds, "verdicts": run.verdicts, "rss_first_quarter": max(first),
            "rss_last_quarter": max(last), "rss_growth": max(last) / max(first)}


def timed_report(directory: Path) -> dict:
    started = time.perf_counter()
    build_report(directory)
    seconds = time.perf_counter() - started
    return {"seconds": seconds, "html_bytes": (directory / "report.html").stat().st_size,
            "pdf_pages": _pdf_pages(directory / "report.pdf")}


def scenario_records(out: Path, campaign) -> dict:
    """{scenario label: its records}, the results to compare between two runs."""
    return {s.label: load_stored(out, s)["records"] for s in campaign.scenarios}


def replicate(source: Path, target: Path, copies: int) -> int:
    """A results directory of ``copies`` times the scenarios of ``source`` (each copy another
    value of the swept value ``copy``, its records relabelled); returns the scenario count."""
    target.mkdir(parents=True)
    results = json.loads((source / "results.json").read_text())
    for name in ("scenarios",):  # the closed-loop CSVs are shared, not copied
        (target / name).symlink_to((source / name).resolve())
    records = list(read_record_table(source / results["records_file"])) if results.get("records_file") \
        else results["records"]
    writer = RecordTableWriter(target / "records.parquet")
    rows = []
    for copy in range(copies):
        suffix = f"/copy={copy}"
        for record in records:
            writer.add({**record, "scenario": record["scenario"] + suffix,
                        "extra": {**record["extra"], "campaign_scenario": record["scenario"] + suffix}})
        for row in results["scenarios"]:
            rows.append({**row, "id": f"{row['id'][:12]}{copy:04x}", "label": row["label"] + suffix,
                         "values": {**row["values"], "copy": copy}})
    writer.close()
    runs = {label + f"/copy={copy}": path for label, path in results.get("closed_loop_runs", {}).items()
            for copy in range(copies)}
    axes = {group: [*names, "copy"] for group, names in results["axes"].items()}
    (target / "results.json").write_text(json.dumps({
        **results, "records": [], "records_file": "records.parquet", "scenarios": rows, "axes": axes,
        "closed_loop_runs": runs, "eigenvalues": dict(list(results.get("eigenvalues", {}).items())[:4])}))
    return len(rows)


#: Appended to a copy of the page: writes when the appendix's first rows are drawn (ms after
#: the navigation started) into the DOM, so the page's own work is read apart from the browser's
#: start-up.
DRAWN_PROBE = ("<script>new MutationObserver(function (changes, observer) {"
               " document.body.setAttribute('data-drawn-ms', String(performance.now())); observer.disconnect(); })"
               ".observe(document.querySelector('#checks-table tbody'), {childList: true});</script></body>")


def chromium_open(page: Path, profile: Path) -> tuple[float, float | None]:
    """Wall time [s] of headless Chromium loading ``page``, running its script to the end (the
    appendix inflated and its first page drawn: virtual time runs until nothing is pending) and
    printing the DOM (--dump-dom); and when, after the navigation started, the appendix was drawn
    [s] (None for a page without it)."""
    probed = page.with_name(f"probed-{page.name}")
    probed.write_text(page.read_text(encoding="utf-8").replace("</body>", DRAWN_PROBE), encoding="utf-8")
    started = time.perf_counter()
    dom = subprocess.run(["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
                          f"--user-data-dir={profile}", "--virtual-time-budget=10000", "--dump-dom", probed.as_uri()],
                         capture_output=True, check=True, timeout=120, text=True).stdout
    seconds = time.perf_counter() - started
    drawn = re.search(r'data-drawn-ms="([0-9.]+)"', dom)
    return seconds, float(drawn.group(1)) / 1000 if drawn else None


def demo_figures(demo: Path) -> dict:
    """The demo campaign (its FMUs those `dipc build` wrote: the campaign file names build/fmus)
    run once, then its report written :data:`DEMO_REPORT_REPEATS` times: the report's wall time
    with its spread, against the campaign's and the :data:`DEMO_REPORT_SECONDS` target."""
    shutil.rmtree(demo, ignore_errors=True)
    started = time.perf_counter()
    run_campaign(load_campaign(DEMO_CAMPAIGN), demo, workers=2, progress=False)
    campaign_seconds = time.perf_counter() - started
    reports = []
    for _ in range(DEMO_REPORT_REPEATS):
        started = time.perf_counter()
        build_report(demo)
        reports.append(time.perf_counter() - started)
    report = spread(reports)
    return {"campaign_seconds": campaign_seconds, "report_seconds": report,
            "report_over_campaign": report["median"] / campaign_seconds,
            "pdf_pages": _pdf_pages(demo / "report.pdf")}


def demo_text(demo: dict) -> str:
    """The line of :func:`demo_figures`."""
    return (f"demo campaign {demo['campaign_seconds']:.1f} s; its report {spread_text(demo['report_seconds'])} "
            f"(median, min .. max of {demo['report_seconds']['repeats']}): {demo['report_over_campaign']:.2f}x the "
            f"campaign; report.pdf {demo['pdf_pages']} pages")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m reports.report_bench", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="folder for report.json and report.txt")
    parser.add_argument("--fmus", type=Path, default=Path("build/fmus"), help="FMU folder (dipc build --out)")
    parser.add_argument("--side", type=int, default=10, help="values per swept axis (side^3 scenarios)")
    parser.add_argument("--demo-only", action="store_true",
                        help="measure only the demo campaign and its report (minutes less; writes report-demo.*)")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.demo_only:
        with tempfile.TemporaryDirectory(prefix="dipc-report-bench-") as folder:
            demo = demo_figures(Path(folder) / "demo")
        write_figures(args.out, "report-demo", {"cpu_count": os.cpu_count(), "load_average": os.getloadavg(),
                                                "demo": demo}, demo_text(demo))
        return 0
    plant = find_plant_fmu(args.fmus, "InvertedDoublePendulum").resolve()
    controller = next(p for p in build_controllers(args.fmus, args.fmus) if p.stem == "LqrController").resolve()
    figures: dict = {"cpu_count": os.cpu_count()}
    with tempfile.TemporaryDirectory(prefix="dipc-report-bench-") as folder:
        folder = Path(folder)
        campaign = load_campaign(sweep_campaign(folder, plant, controller, args.side))
        figures["scenarios"] = len(campaign.scenarios)
        figures["campaign"] = run_with_memory(campaign, folder / "local", workers=2)
        figures["report"] = timed_report(folder / "local")
        figures["report_over_campaign"] = figures["report"]["seconds"] / figures["campaign"]["seconds"]

        import distributed  # only this benchmark and the tests start a cluster

        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                      dashboard_address=None) as cluster:
            started = time.perf_counter()
            run_campaign(campaign, folder / "dask", scheduler=cluster.scheduler_address, progress=False)
            figures["dask_seconds"] = time.perf_counter() - started
        figures["dask_same_records"] = (scenario_records(folder / "local", campaign)
                                        == scenario_records(folder / "dask", campaign))

        figures["large_scenarios"] = replicate(folder / "local", folder / "large", COPIES)
        figures["large_report"] = timed_report(folder / "large")
        figures["large_over_small_report"] = figures["large_report"]["seconds"] / figures["report"]["seconds"]
        empty = folder / "empty.html"
        empty.write_text("<!DOCTYPE html><html><body></body></html>")
        chromium_open(empty, folder / "warm-up")  # the first start fills the disk cache
        # The fastest of three: other load on the machine only ever slows a run down.
        figures["chromium_empty_seconds"] = min(chromium_open(empty, folder / f"empty-{k}")[0] for k in range(3))
        opened = [chromium_open(folder / "large" / "report.html", folder / f"large-{k}") for k in range(3)]
        figures["chromium_large_seconds"], figures["chromium_large_drawn_seconds"] = min(opened)

        figures["demo"] = demo_figures(folder / "demo")
        figures["inline_records_limit"] = aggregation.INLINE_RECORDS

    small, large = figures["report"], figures["large_report"]
    checks = {
        "report faster than the campaign": figures["report_over_campaign"] < 1,
        "report.html <= 10 MB": small["html_bytes"] <= HTML_LIMIT_BYTES,
        "report.pdf <= 40 pages": small["pdf_pages"] <= PDF_PAGE_LIMIT,
        "10,000-scenario report.html <= 10 MB": large["html_bytes"] <= HTML_LIMIT_BYTES,
        # The page's own time, navigation to the appendix drawn: the browser's start-up (the empty
        # page's wall time) is the machine's, and grows with its load.
        "10,000-scenario report drawn in Chromium in < 3 s": figures["chromium_large_drawn_seconds"] < OPEN_LIMIT_SECONDS,
        "10,000-scenario report opens within 3 s of an empty page":
            figures["chromium_large_seconds"] - figures["chromium_empty_seconds"] < OPEN_LIMIT_SECONDS,
        "Dask gives the same records": figures["dask_same_records"],
        "runner memory flat": figures["campaign"]["rss_growth"] <= MEMORY_GROWTH_TARGET,
        "demo PDF <= 15 pages": figures["demo"]["pdf_pages"] <= DEMO_PDF_PAGE_LIMIT,
        f"demo report <= {DEMO_REPORT_SECONDS:g} s": figures["demo"]["report_seconds"]["median"] <= DEMO_REPORT_SECONDS,
        f"demo report <= {DEMO_REPORT_OVER_CAMPAIGN:g}x its campaign":
            figures["demo"]["report_over_campaign"] <= DEMO_REPORT_OVER_CAMPAIGN,
    }
    figures["targets"] = checks
    mib = 2 ** 20
    campaign_figures = figures["campaign"]
    lines = [
        f"report benchmark: {figures['scenarios']} closed-loop scenarios (LQR, 10 s at 10 ms), 2 workers, "
        f"{os.cpu_count()} cores",
        f"  campaign {campaign_figures['seconds']:.1f} s ({campaign_figures['verdicts']}); report "
        f"(html + pdf + junit + summary) {small['seconds']:.1f} s: {figures['report_over_campaign']:.2f}x the "
        f"campaign; report.html {small['html_bytes'] / mib:.2f} MiB, report.pdf {small['pdf_pages']} pages",
        f"  runner memory: {campaign_figures['rss_first_quarter'] / mib:.0f} MiB in the first quarter of the "
        f"scenarios, {campaign_figures['rss_last_quarter'] / mib:.0f} MiB in the last ({campaign_figures['rss_growth']:.2f}x)",
        f"  Dask LocalCluster (2 workers): {figures['dask_seconds']:.1f} s, same records as the local pool: "
        f"{figures['dask_same_records']}",
        f"  {figures['large_scenarios']} scenarios: report {large['seconds']:.1f} s "
        f"({figures['large_over_small_report']:.2f}x the {figures['scenarios']}-scenario report), report.html "
        f"{large['html_bytes'] / mib:.2f} MiB, report.pdf {large['pdf_pages']} pages; headless Chromium opens it in "
        f"{figures['chromium_large_seconds']:.2f} s, its appendix drawn {figures['chromium_large_drawn_seconds']:.2f} s "
        f"after the navigation started (an empty page: {figures['chromium_empty_seconds']:.2f} s)",
        "  " + demo_text(figures["demo"]),
        "  targets: " + "; ".join(f"{name}: {'met' if met else 'NOT met'}" for name, met in checks.items()),
    ]
    write_figures(args.out, "report", figures, "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
