"""Benchmark of the campaign runner: ``python -m validation.bench --out DIR``.

One campaign of closed-loop scenarios (suite plant, FMI 2.0 Co-Simulation; 10 s at 1 ms; the
initial angle varies; trajectories stored as Parquet) runs with the native LQR controller
(``DIPC.Controllers.LqrController``: the C stepping loop) on 1 and 2 local worker processes and
on a Dask ``LocalCluster`` of 2 single-threaded worker processes, and with the Python LQR
controller FMU (pythonfmu: the Python loop) on 2 workers, the campaign as it ran before the
native loop. Figures:

- scenarios per minute with 1 and 2 workers and their ratio (target :data:`TARGET_SPEED_UP`),
  and the time of the native campaign on 2 workers against the Python one (target
  :data:`TARGET_NATIVE_SPEED_UP`);
- the overhead per scenario outside the stepping (target :data:`TARGET_OVERHEAD_SECONDS`):
  the 1-worker wall time per scenario less its stepping, everything else of the campaign
  included (checks, encoding, sending and storing the results);
  wall-clock time of the whole :func:`~validation.campaign.runner.run_campaign` call, worker
  start-up included, the time of storing a trajectory (encoding and writing), and the workers'
  occupancy (time running and storing scenarios over workers x wall time: below 1 is the
  runner's overhead; a low speed-up at high occupancy means the cores are shared with other
  load, shown by the load average and by the workers' CPU time falling below their wall
  time), and the rate once the workers run (first scenario start to last end);
- the share of a scenario's time spent on start-up (loading the FMUs: extraction and their
  libraries; instantiation and initialisation; freeing them and deleting the extracted files)
  against stepping, for the first scenario of each worker (cold: the controller FMU's
  embedded Python imports numpy/scipy, the plant library is loaded for the first time) and for
  the later ones (warm: the worker process and its imports are reused);
- the largest peak resident memory of a worker process (numpy, scipy and pandas loaded, a
  plant and a Python controller FMU instantiated, a 60 s result at 1 ms held).

- the bytes stored per scenario (its trajectory files and ``records.json``), in the campaign's
  default trajectory format.

Each configuration runs ``--repeats`` times, interleaved, and its fastest run counts (other
load only ever slows a run down); an untimed run comes first, and each run's results are
deleted and flushed to disk before the next starts. Writes ``DIR/campaign.json`` and
``DIR/campaign.txt``.

The cost of loading campaign files is measured apart (``--loading-only`` runs it alone), with
its spread over :data:`LOADING_REPEATS` runs (min, median, max): loading and expanding a file of
:data:`LOADING_SCENARIOS` scenarios (target :data:`TARGET_LOAD_SECONDS`), and reporting a file of
:data:`REPORTED_PROBLEMS` problems (target :data:`TARGET_REPORT_SECONDS`). Writes
``DIR/campaign_loading.json`` and ``.txt``.
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cosim.bench import spread, spread_text
from cosim.controllers import build_controllers, find_plant_fmu
from cosim.controllers.native import NATIVE_SUBFOLDER, build_native_controllers
from fmu.files import write_figures
from validation.campaign.definition import CampaignError
from validation.campaign.expansion import load_campaign
from validation.campaign.outcome import COSIM_PHASES
from validation.campaign.runner import run_campaign
from validation.campaign.storage import RECORDS_FILE, load_stored, scenario_folder

TARGET_SPEED_UP = 1.8  # 2 workers against 1, in scenarios per minute
TARGET_NATIVE_SPEED_UP = 5.0  # native campaign against the Python controllers' campaign, 2 workers
TARGET_OVERHEAD_SECONDS = 0.010  # per scenario, outside the stepping
SCENARIO_COUNT = 2000
STOP_TIME, STEP_SIZE = 10.0, 1e-3  # s
TARGET_LOAD_SECONDS = 0.3  # loading and expanding a campaign file of LOADING_SCENARIOS scenarios
TARGET_REPORT_SECONDS = 0.1  # reporting the problems of a file of REPORTED_PROBLEMS problems
LOADING_SCENARIOS = 10_000  # a 100 x 100 sweep
REPORTED_PROBLEMS = 100
LOADING_REPEATS = 7

CAMPAIGN = """
[campaign]
name = "bench"

[plants.inverted]
fmu = "{plant}"
configuration = "inverted"

[controllers.lqr]
fmu = "{controller}"

[[scenarios]]
name = "bench"
checks = ["closed_loop"]
plants = ["inverted"]
controllers = ["lqr"]
stop_time = {stop_time}
step_size = {step_size}
initial = {{ theta1 = {angles} }}
"""


def bench_campaign(folder: Path, plant: Path, controller: Path, count: int) -> Path:
    """Write the benchmark campaign (``count`` scenarios, theta1 from 0.01 to 0.2 rad)."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "bench.toml"
    angles = [round(float(a), 6) for a in np.linspace(0.01, 0.2, count)]
    path.write_text(CAMPAIGN.format(plant=plant, controller=controller, stop_time=STOP_TIME,
                                    step_size=STEP_SIZE, angles=angles))
    return path


def measure(campaign_path: Path, workers: int, out_dir: Path, scheduler: str | None = None) -> dict:
    """Run the campaign into an empty ``out_dir`` with ``workers`` local workers, or on the Dask
    ``scheduler`` (of ``workers`` workers); return its figures."""
    campaign = load_campaign(campaign_path)
    started, started_cpu = time.perf_counter(), time.process_time()
    run = run_campaign(campaign, out_dir, workers=workers, scheduler=scheduler, progress=False)
    seconds, runner_cpu = time.perf_counter() - started, time.process_time() - started_cpu
    stored = [load_stored(out_dir, s) for s in campaign.scenarios]
    timings = [record["timings"] for record in stored]
    stored_bytes = sum((out_dir / relative).stat().st_size for record in stored for relative in record["files"].values())
    stored_bytes += sum((scenario_folder(out_dir, s) / RECORDS_FILE).stat().st_size for s in campaign.scenarios)
    first_of_worker, cold, warm = set(), [], []
    for timing in sorted(timings, key=lambda t: t["started"]):
        (warm if timing["worker_pid"] in first_of_worker else cold).append(timing)
        first_of_worker.add(timing["worker_pid"])

    def shares(group: list[dict]) -> dict:
        total = sum(t["total"] for t in group)
        return {"scenarios": len(group), "mean_seconds": total / len(group) if group else None,
                **{f"{phase}_share": sum(t[phase] for t in group) / total if total else None
                   for phase in ("startup", *COSIM_PHASES)}}

    stepping, storing = sum(t["stepping"] for t in timings), sum(t["store"] for t in timings)
    busy = sum(t["total"] for t in timings) + storing  # the workers store their scenarios themselves
    running = max(t["started"] + t["total"] + t["store"] for t in timings) - min(t["started"] for t in timings)
    return {"workers": workers, "dask": scheduler is not None, "scenarios": len(campaign.scenarios),
            "verdicts": run.verdicts,
            "overhead_seconds_per_scenario": (workers * seconds - stepping) / len(campaign.scenarios),
            "stepping_seconds_per_scenario": stepping / len(campaign.scenarios),
            "store_seconds_per_scenario": storing / len(campaign.scenarios),
            "trajectory_format": campaign.trajectory_format,
            "stored_bytes_per_scenario": stored_bytes / len(campaign.scenarios),
            "load_average": os.getloadavg()[0], "wall_seconds": seconds,
            "scenarios_per_minute": 60.0 * len(campaign.scenarios) / seconds,
            "running_scenarios_per_minute": 60.0 * len(campaign.scenarios) / running,
            "occupancy": busy / (workers * seconds),
            "cpu_share": sum(t["cpu"] for t in timings) / sum(t["total"] for t in timings),
            "runner_cpu_seconds": runner_cpu,
            "worker_peak_rss_bytes": max(t["peak_rss_bytes"] for t in timings),
            "cold": shares(cold), "warm": shares(warm)}


def measure_dask(campaign_path: Path, workers: int, out_dir: Path) -> dict:
    """:func:`measure` on a Dask ``LocalCluster`` of ``workers`` single-threaded processes
    (started before and stopped after the timed campaign)."""
    import dask
    import distributed

    with dask.config.set({"distributed.scheduler.worker-saturation": 1.0}), distributed.LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        return measure(campaign_path, workers, out_dir, cluster.scheduler_address)


def _describe(label: str, run: dict) -> list[str]:
    lines = [f"  {label}: {run['scenarios_per_minute']:.0f} scenarios/min ({run['wall_seconds']:.1f} s wall; "
             f"stepping {1e3 * run['stepping_seconds_per_scenario']:.1f} ms and everything else "
             f"{1e3 * run['overhead_seconds_per_scenario']:.1f} ms per scenario and worker, of which storing the "
             f"trajectory {1e3 * run['store_seconds_per_scenario']:.1f} ms; stored "
             f"{run['stored_bytes_per_scenario'] / 2**20:.2f} MiB per scenario ({run['trajectory_format']}); workers busy "
             f"{100 * run['occupancy']:.0f} % of the wall time, on a core {100 * run['cpu_share']:.0f} % of that; "
             f"load average {run['load_average']:.2f}); the runner's own CPU {run['runner_cpu_seconds']:.2f} s; "
             f"a worker's peak memory {run['worker_peak_rss_bytes'] / 2**20:.0f} MiB; verdicts {run['verdicts']}"]
    for kind in ("cold", "warm"):
        group = run[kind]
        if group["scenarios"]:
            phases = ", ".join(f"{phase} {100 * group[f'{phase}_share']:.1f} %" for phase in COSIM_PHASES)
            lines.append(f"    {kind} ({group['scenarios']}): {group['mean_seconds'] * 1e3:.1f} ms/scenario in the "
                         f"worker, start-up {100 * group['startup_share']:.1f} % ({phases})")
    return lines


LOADING_CAMPAIGN = """
[campaign]
name = "loading"

[plants.inverted]
fmu = "{plant}"
configuration = "inverted"

[controllers.lqr]
fmu = "{controller}"
"""


def bench_loading(folder: Path, plant: Path, controller: Path) -> tuple[dict, list[str]]:
    """Time :func:`load_campaign` on a sweep of :data:`LOADING_SCENARIOS` closed-loop scenarios
    (100 masses x 100 angles), their ids included, and on a file with :data:`REPORTED_PROBLEMS` problems (each of 50
    groups with a value that is not a number and an unknown key), through the rendering of its
    message; the figures and their lines of text."""
    folder.mkdir(parents=True, exist_ok=True)
    head = LOADING_CAMPAIGN.format(plant=plant, controller=controller)
    side = round(LOADING_SCENARIOS ** 0.5)
    masses = [round(0.5 + 0.01 * i, 6) for i in range(side)]
    angles = [round(0.001 * (i + 1), 6) for i in range(side)]
    sweep = folder / "sweep.toml"
    sweep.write_text(head + f"""
[[scenarios]]
name = "sweep"
checks = ["closed_loop"]
plants = ["inverted"]
controllers = ["lqr"]
stop_time = 10.0
step_size = 1e-3
parameters = {{ m3 = {masses} }}
initial = {{ theta1 = {angles} }}
""")
    faulty = folder / "problems.toml"
    faulty.write_text(head + "".join(f"""
[[scenarios]]
name = "group{index}"
checks = ["closed_loop"]
plants = ["inverted"]
parameters = {{ m3 = [1.0, "heavy"] }}
stop_tme = 1.0
""" for index in range(REPORTED_PROBLEMS // 2)))

    def load_sweep() -> int:
        # The ids too (hashes of each scenario's definition): the runner needs every one at its start.
        return len({scenario.id for scenario in load_campaign(sweep).scenarios})

    def report_problems() -> int:
        try:
            load_campaign(faulty)
        except CampaignError as error:
            str(error)
            return len(error.problems)
        raise AssertionError("the faulty file loaded")

    figures = {}
    for name, run, expected in (("load_and_expand", load_sweep, LOADING_SCENARIOS),
                                ("report_problems", report_problems, REPORTED_PROBLEMS)):
        run()  # untimed: imports, the FMUs' model descriptions in the page cache
        seconds = []
        for _ in range(LOADING_REPEATS):
            started = time.perf_counter()
            count = run()
            seconds.append(time.perf_counter() - started)
            assert count == expected, (name, count)
        figures[name] = {"count": count, "seconds": spread(seconds)}
    figures["targets"] = {"load_and_expand": TARGET_LOAD_SECONDS, "report_problems": TARGET_REPORT_SECONDS}
    figures["targets_met"] = {name: figures[name]["seconds"]["median"] <= target
                              for name, target in figures["targets"].items()}
    lines = [f"campaign files: loading (median (min .. max) of {LOADING_REPEATS})"]
    for name, what in (("load_and_expand", f"load and expand {LOADING_SCENARIOS} scenarios (100 x 100 sweep)"),
                       ("report_problems", f"report a file of {REPORTED_PROBLEMS} problems")):
        figure, target = figures[name]["seconds"], figures["targets"][name]
        lines.append(f"  {what}: {spread_text(figure, digits=3)} (target "
                     f"median <= {target:g} s: {'met' if figures['targets_met'][name] else 'NOT met'})")
    return figures, lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m validation.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="folder for campaign.json and campaign.txt")
    parser.add_argument("--fmus", type=Path, default=Path("build/fmus"), help="plant FMU folder (dipc build --out)")
    parser.add_argument("--scenarios", type=int, default=SCENARIO_COUNT, help="scenarios in the campaign")
    parser.add_argument("--python-scenarios", type=int, help="scenarios of the Python controllers' campaign "
                        "(default: as many; fewer keep the bench short, its rate is per scenario)")
    parser.add_argument("--repeats", type=int, default=2, help="runs per configuration, interleaved; the fastest "
                        "counts")
    parser.add_argument("--loading-only", action="store_true", help="only the loading of campaign files")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    plant = find_plant_fmu(args.fmus, "InvertedDoublePendulum").resolve()
    python_controller = next(p for p in build_controllers(args.fmus, args.fmus) if p.stem == "LqrController").resolve()
    with tempfile.TemporaryDirectory(prefix="dipc-bench-loading-") as folder:
        loading, loading_lines = bench_loading(Path(folder), plant, python_controller)
    write_figures(args.out, "campaign_loading", loading, "\n".join(loading_lines))
    print("\n".join(loading_lines))
    if args.loading_only:
        return 0
    build_native_controllers(args.fmus)
    native_controller = (args.fmus / NATIVE_SUBFOLDER / "fmi2" / "LqrController.fmu").resolve()
    configurations = {"native, 1 worker": ("native", 1, measure), "native, 2 workers": ("native", 2, measure),
                      "native, Dask LocalCluster of 2 workers": ("native", 2, measure_dask),
                      "Python controllers, 2 workers": ("python", 2, measure)}
    with tempfile.TemporaryDirectory(prefix="dipc-bench-") as folder:
        campaigns = {"native": bench_campaign(Path(folder) / "native", plant, native_controller, args.scenarios),
                     "python": bench_campaign(Path(folder) / "python", plant, python_controller,
                                              args.python_scenarios or args.scenarios)}
        # Interleaved repeats, the fastest counting: other load on the machine slows a run down,
        # never speeds it up, so the fastest is the closest to the code's own figure.
        repeats = {label: [] for label in configurations}

        def run_once(kind: str, workers: int, run, out_dir: Path) -> dict:
            figures = run(campaigns[kind], workers, out_dir)
            # A run leaves gigabytes of trajectories in the page cache, which the kernel writes
            # to disk over the next half minute: deleted and flushed before the next run, so
            # each run pays for its own writing only (and the disk is not filled).
            shutil.rmtree(out_dir)
            os.sync()
            return figures

        # Untimed first: the first campaign after start-up also pays for touching memory the
        # machine never used (a virtual machine's host backs a guest page at its first use,
        # doubling the cost of the page cache a run writes), which would slow only the first run.
        os.sync()
        run_once("native", 2, measure, Path(folder) / "warm-up")
        for repeat in range(args.repeats):
            for label, (kind, workers, run) in configurations.items():
                repeats[label].append(run_once(kind, workers, run, Path(folder) / f"out-{repeat}-"
                                                                                 f"{label.replace(' ', '_')}"))
    runs = {label: max(runs, key=lambda r: r["scenarios_per_minute"]) for label, runs in repeats.items()}
    one, two = runs["native, 1 worker"], runs["native, 2 workers"]
    python = runs["Python controllers, 2 workers"]
    speed_up = two["scenarios_per_minute"] / one["scenarios_per_minute"]
    native_speed_up = two["scenarios_per_minute"] / python["scenarios_per_minute"]
    overhead = one["overhead_seconds_per_scenario"]
    figures = {"stop_time": STOP_TIME, "step_size": STEP_SIZE, "cpu_count": os.cpu_count(), "runs": runs,
               "all_runs": repeats, "speed_up": speed_up, "native_speed_up": native_speed_up,
               "overhead_seconds_per_scenario": overhead,
               "targets": {"speed_up": TARGET_SPEED_UP, "native_speed_up": TARGET_NATIVE_SPEED_UP,
                           "overhead_seconds_per_scenario": TARGET_OVERHEAD_SECONDS},
               "targets_met": {"speed_up": speed_up >= TARGET_SPEED_UP,
                               "native_speed_up": native_speed_up >= TARGET_NATIVE_SPEED_UP,
                               "overhead": overhead <= TARGET_OVERHEAD_SECONDS}}
    verdict = {True: "met", False: "NOT met"}
    met = figures["targets_met"]
    lines = [f"campaign benchmark: closed-loop scenarios (LQR, {STOP_TIME:g} s at {STEP_SIZE:g} s, Parquet), "
             f"{args.scenarios} native, {args.python_scenarios or args.scenarios} with Python controllers; "
             f"{os.cpu_count()} cores, fastest of {args.repeats}"]
    for label, run in runs.items():
        lines += _describe(label, run)
    lines.append(f"  speed-up 2 vs 1 workers (native): {speed_up:.2f}x (target >= {TARGET_SPEED_UP}x: "
                 f"{verdict[met['speed_up']]})")
    lines.append(f"  native against Python controllers, 2 workers: {native_speed_up:.2f}x as many scenarios per "
                 f"minute (target >= {TARGET_NATIVE_SPEED_UP}x: {verdict[met['native_speed_up']]}); a "
                 f"{args.scenarios}-scenario native campaign takes "
                 f"{args.scenarios / two['scenarios_per_minute'] * 60:.1f} s on 2 workers")
    lines.append(f"  overhead per scenario outside the stepping (native, 1 worker): {overhead * 1e3:.1f} ms (target "
                 f"<= {TARGET_OVERHEAD_SECONDS * 1e3:g} ms: {verdict[met['overhead']]})")
    write_figures(args.out, "campaign", figures, "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
