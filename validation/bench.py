"""Benchmark of the campaign runner: ``python -m validation.bench --out DIR``.

One campaign of closed-loop scenarios (suite plant, FMI 2.0 Co-Simulation, with the Python LQR
controller FMU; 10 s at 1 ms; the initial angle varies) runs with 1 and then 2 local worker
processes. Figures:

- scenarios per minute with 1 and 2 workers and their ratio (target :data:`TARGET_SPEED_UP`),
  wall-clock time of the whole :func:`~validation.campaign_runner.run_campaign` call, worker
  start-up included, and the workers' occupancy (time in scenarios over workers x wall time:
  below 1 is the runner's overhead; a low speed-up at high occupancy means the cores are
  shared with other load, shown by the load average and by the workers' CPU time falling below
  their wall time), and the rate once the workers run (first scenario start to last end);
- the share of a scenario's time spent on start-up (loading the FMUs: extraction and their
  libraries; instantiation and initialisation; freeing them and deleting the extracted files)
  against stepping, for the first scenario of each worker (cold: the controller FMU's
  embedded Python imports numpy/scipy, the plant library is loaded for the first time) and for
  the later ones (warm: the worker process and its imports are reused);
- the largest peak resident memory of a worker process (numpy, scipy and pandas loaded, a
  plant and a Python controller FMU instantiated, a 60 s result at 1 ms held).

Writes ``DIR/campaign.json`` and ``DIR/campaign.txt``.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cosim.controllers import build_controllers, find_plant_fmu
from validation.campaign import load_campaign
from validation.campaign_runner import COSIM_PHASES, load_stored, run_campaign

TARGET_SPEED_UP = 1.8  # 2 workers against 1, in scenarios per minute
SCENARIO_COUNT = 24
# Scenarios long enough (about 1.5 s of stepping each) that the fixed costs of starting the
# worker pool do not hide the parallel speed-up of the stepping itself.
STOP_TIME, STEP_SIZE = 60.0, 1e-3  # s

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
    path = folder / "bench.toml"
    angles = [round(float(a), 6) for a in np.linspace(0.01, 0.2, count)]
    path.write_text(CAMPAIGN.format(plant=plant, controller=controller, stop_time=STOP_TIME,
                                    step_size=STEP_SIZE, angles=angles))
    return path


def measure(campaign_path: Path, workers: int, out_dir: Path) -> dict:
    """Run the campaign into an empty ``out_dir`` with ``workers`` workers; return its figures."""
    campaign = load_campaign(campaign_path)
    started, started_cpu = time.perf_counter(), time.process_time()
    run = run_campaign(campaign, out_dir, workers=workers, progress=False)
    seconds, runner_cpu = time.perf_counter() - started, time.process_time() - started_cpu
    timings = [load_stored(out_dir, s)["timings"] for s in campaign.scenarios]
    first_of_worker, cold, warm = set(), [], []
    for timing in sorted(timings, key=lambda t: t["started"]):
        (warm if timing["worker_pid"] in first_of_worker else cold).append(timing)
        first_of_worker.add(timing["worker_pid"])

    def shares(group: list[dict]) -> dict:
        total = sum(t["total"] for t in group)
        return {"scenarios": len(group), "mean_seconds": total / len(group) if group else None,
                **{f"{phase}_share": sum(t[phase] for t in group) / total if total else None
                   for phase in ("startup", *COSIM_PHASES)}}

    busy = sum(t["total"] for t in timings)
    running = max(t["started"] + t["total"] for t in timings) - min(t["started"] for t in timings)
    return {"workers": workers, "scenarios": len(campaign.scenarios), "verdicts": run.verdicts,
            "load_average": os.getloadavg()[0], "wall_seconds": seconds,
            "scenarios_per_minute": 60.0 * len(campaign.scenarios) / seconds,
            "running_scenarios_per_minute": 60.0 * len(campaign.scenarios) / running,
            "occupancy": busy / (workers * seconds), "cpu_share": sum(t["cpu"] for t in timings) / busy,
            "runner_cpu_seconds": runner_cpu,
            "worker_peak_rss_bytes": max(t["peak_rss_bytes"] for t in timings),
            "cold": shares(cold), "warm": shares(warm)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m validation.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="folder for campaign.json and campaign.txt")
    parser.add_argument("--fmus", type=Path, default=Path("build/fmus"), help="plant FMU folder (dipc build --out)")
    parser.add_argument("--scenarios", type=int, default=SCENARIO_COUNT, help="scenarios in the campaign")
    parser.add_argument("--repeats", type=int, default=2, help="runs per worker count; the fastest counts")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    plant = find_plant_fmu(args.fmus, "InvertedDoublePendulum").resolve()
    controller = next(p for p in build_controllers(args.fmus, args.fmus) if p.stem == "LqrController").resolve()
    with tempfile.TemporaryDirectory(prefix="dipc-bench-") as folder:
        campaign_path = bench_campaign(Path(folder), plant, controller, args.scenarios)
        # Interleaved repeats, the fastest counting: other load on the machine slows a run down,
        # never speeds it up, so the fastest is the closest to the code's own figure.
        repeats = [measure(campaign_path, workers, Path(folder) / f"out-{workers}-{repeat}")
                   for repeat in range(args.repeats) for workers in (1, 2)]
    runs = [max((r for r in repeats if r["workers"] == workers), key=lambda r: r["scenarios_per_minute"])
            for workers in (1, 2)]
    speed_up = runs[1]["scenarios_per_minute"] / runs[0]["scenarios_per_minute"]
    running_speed_up = runs[1]["running_scenarios_per_minute"] / runs[0]["running_scenarios_per_minute"]
    figures = {"stop_time": STOP_TIME, "step_size": STEP_SIZE, "cpu_count": os.cpu_count(), "runs": runs,
               "all_runs": repeats, "speed_up": speed_up, "running_speed_up": running_speed_up,
               "target_speed_up": TARGET_SPEED_UP, "meets_target": speed_up >= TARGET_SPEED_UP}
    (args.out / "campaign.json").write_text(json.dumps(figures, indent=1))
    lines = [f"campaign benchmark: {args.scenarios} closed-loop scenarios (LQR, {STOP_TIME:g} s at "
             f"{STEP_SIZE:g} s), {os.cpu_count()} cores, fastest of {args.repeats}"]
    for run in runs:
        lines.append(f"  {run['workers']} worker(s): {run['scenarios_per_minute']:.1f} scenarios/min "
                     f"({run['wall_seconds']:.1f} s wall; workers busy {100 * run['occupancy']:.0f} % of it, on "
                     f"a core {100 * run['cpu_share']:.0f} % of that; load average {run['load_average']:.2f}); "
                     f"{run['running_scenarios_per_minute']:.1f} scenarios/min once the workers run; the "
                     f"runner's own CPU {run['runner_cpu_seconds']:.2f} s; a worker's peak memory "
                     f"{run['worker_peak_rss_bytes'] / 2**20:.0f} MiB")
        for kind in ("cold", "warm"):
            group = run[kind]
            if group["scenarios"]:
                phases = ", ".join(f"{phase} {100 * group[f'{phase}_share']:.1f} %" for phase in COSIM_PHASES)
                lines.append(f"    {kind} ({group['scenarios']}): {group['mean_seconds']:.3f} s/scenario, start-up "
                             f"{100 * group['startup_share']:.1f} % ({phases})")
    lines.append(f"  speed-up 2 vs 1 workers: {speed_up:.2f}x (target >= {TARGET_SPEED_UP}x: "
                 f"{'met' if speed_up >= TARGET_SPEED_UP else 'NOT met'}); once the workers run: "
                 f"{running_speed_up:.2f}x")
    text = "\n".join(lines)
    (args.out / "campaign.txt").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
