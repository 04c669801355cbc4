"""Benchmark of the plant FMUs: build time, Co-Simulation cost, and the physical floor.

The floor is a plain C RK4 of the hand-written equations of motion, compiled in the same run
with the same flags, at a step chosen so that its error against the reference integration
(validation.truth at 1e-12) is no larger than the FMU's. The same harness counts the heap
memory an initialised instance and a saved FMU state hold. Figures are written to
``OUT/fmu.json`` and ``OUT/fmu.txt``. Run: ``python -m fmu.bench --out DIR``.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np
from fmpy import read_model_description

from .build import FMI_HEADERS, build_model, exporter_hash, find_compiler
from .files import write_atomically
from .frontend import load_package

MODELICA = Path(__file__).resolve().parent.parent / "modelica"
HARNESS = Path(__file__).resolve().parent / "benchmark" / "floor.c"
THETA1, STOP, TOLERANCE = 0.5, 3.0, 1e-8
REPEATS = 5
# The reference (DOP853 at 1e-12) is itself uncertain at about 1e-9 after 3 s of unstable motion,
# so accuracies below this resolution are not distinguished: the floor is asked for no better.
ERROR_RESOLUTION = 1e-8
MEMORY_INSTANCES = 1000  # enough that allocator rounding averages out


def _build_times(work: Path) -> dict[str, float]:
    package = load_package(MODELICA)
    seed = exporter_hash()
    times = {}
    for name in package.model_names():
        for version in (2, 3):
            start = time.perf_counter()
            build_model(package, name, version, work / "fmus", seed, force=True)
            times[f"{name} FMI {version}"] = time.perf_counter() - start
    return times


def _compile_harness(fmu: Path, work: Path) -> Path:
    sources = work / "sources"
    with zipfile.ZipFile(fmu) as archive:
        for member in archive.namelist():
            if member.startswith("sources/"):
                archive.extract(member, work)
    c_files = [str(p) for p in sources.glob("*.c")]  # an FMI 2 FMU: fmi2Functions.c, the core, the model
    binary = work / "floor"
    subprocess.run([find_compiler(), "-O2", "-std=c99", f"-I{sources}", f"-I{FMI_HEADERS}", str(HARNESS), *c_files,
                    "-Wl,--wrap=model_derivatives", "-lm", "-o", str(binary)], check=True, capture_output=True)
    return binary


def _run(binary: Path, *args) -> list[float]:
    output = subprocess.run([str(binary), *map(str, args)], check=True, capture_output=True, text=True).stdout
    return [float(v) for v in output.split()]


def _best_of(binary: Path, *args) -> tuple[float, int, np.ndarray]:
    runs = [_run(binary, *args) for _ in range(REPEATS)]
    seconds = min(r[0] for r in runs)
    return seconds, int(runs[0][1]), np.array(runs[0][2:])


def _floor_at_accuracy(binary: Path, reference: np.ndarray, target_error: float) -> dict:
    """The largest RK4 step (0.01 s halved) whose error is no larger than ``target_error``, and its cost."""
    step = 0.01
    target_error = max(target_error, ERROR_RESOLUTION)
    while True:
        seconds, calls, state = _best_of(binary, "rk4", step, STOP, THETA1)
        error = float(np.abs(state - reference).max())
        if error <= target_error or step < 1e-6:
            return {"step": step, "seconds": seconds, "rhs_calls": calls, "max_error": error}
        step /= 2


def run(out: Path) -> dict:
    """Run the benchmark; write and return the figures."""
    from validation import truth  # reference only; the benchmark is not a pipeline stage

    out.mkdir(parents=True, exist_ok=True)
    reference = truth.simulate(truth.PlantParameters(), [0, THETA1, 0, 0, 0, 0], [0.0, STOP])[-1]
    with tempfile.TemporaryDirectory(prefix="dipc-bench-") as tmp:
        work = Path(tmp)
        build_times = _build_times(work)
        fmu = work / "fmus" / "fmi2" / "InvertedDoublePendulum.fmu"
        guid = read_model_description(str(fmu)).guid
        binary = _compile_harness(fmu, work)
        rhs_seconds = min(_run(binary, "rhs", 2_000_000)[0] for _ in range(REPEATS))
        cs, floors = {}, {}
        for label, step in (("one doStep over 3 s", STOP), ("doStep every 1 ms", 1e-3)):
            seconds, calls, state = _best_of(binary, "fmu", TOLERANCE, step, STOP, THETA1, guid)
            cs[label] = {"seconds": seconds, "rhs_calls": calls, "steps": int(round(STOP / step)),
                         "seconds_per_step": seconds / round(STOP / step),
                         "max_error": float(np.abs(state - reference).max())}
            floors[label] = _floor_at_accuracy(binary, reference, cs[label]["max_error"])
        instance_bytes, state_bytes = _run(binary, "memory", MEMORY_INSTANCES, guid)
    figures = {
        "build_seconds_per_fmu": build_times,
        "rhs_seconds_per_evaluation": rhs_seconds,
        "co_simulation": cs,
        "rk4_floor_at_equal_accuracy": floors,
        "ratio_fmu_to_floor": {label: v["seconds"] / floors[label]["seconds"] for label, v in cs.items()},
        "heap_bytes_per_instance": instance_bytes, "heap_bytes_per_fmu_state": state_bytes,
        "conditions": {"theta1_rad": THETA1, "stop_s": STOP, "tolerance": TOLERANCE, "best_of": REPEATS},
    }
    write_atomically(out / "fmu.json", json.dumps(figures, indent=2))
    lines = ["Plant FMU benchmark (inverted, theta1 = 0.5 rad, 3 s, tolerance 1e-8)"]
    lines += [f"  build {name}: {seconds:.2f} s" for name, seconds in build_times.items()]
    lines.append(f"  right-hand side: {rhs_seconds * 1e9:.0f} ns per evaluation")
    for label, v in cs.items():
        floor = floors[label]
        lines.append(f"  CS, {label}: {v['seconds'] * 1e3:.2f} ms, {v['seconds_per_step'] * 1e6:.2f} us/step, "
                     f"{v['rhs_calls']} RHS calls, error {v['max_error']:.1e}")
        lines.append(f"    floor at that accuracy, C RK4 h = {floor['step']:g} s: {floor['seconds'] * 1e3:.2f} ms, "
                     f"{floor['rhs_calls']} RHS calls, error {floor['max_error']:.1e}")
    lines += [f"  ratio FMU / floor ({label}): {ratio:.2f} (target <= 2)"
              for label, ratio in figures["ratio_fmu_to_floor"].items()]
    lines.append(f"  memory: {instance_bytes:.0f} heap bytes per initialised instance, {state_bytes:.0f} per "
                 f"FMU state (glibc's bytes in use, over {MEMORY_INSTANCES} instances)")
    write_atomically(out / "fmu.txt", "\n".join(lines) + "\n")
    print("\n".join(lines))
    return figures


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/bench"))
    run(parser.parse_args(argv).out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
