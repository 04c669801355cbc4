"""Benchmark of the plant FMUs: build time, Co-Simulation cost against a floor that can fail.

The floor is the FMU's own embedded Dormand-Prince (the core's ``do_step``: same tableau, error
control and tolerance) called directly, without the FMI layer, on the hand-written equations of
motion instead of the generated code, compiled in the same run with the same flags. The ratio
FMU / floor is then the cost of the FMI wrapper and of the generated right-hand side, at the
same accuracy (both integrations take the same steps, so their RHS calls and errors against the
reference, validation.truth at 1e-12, are reported side by side). The physics floor, the
hand-written RHS's cost times the calls the integration needs, is a reference line below both.
FMU and floor runs alternate, and the spread of the repeats is reported. The same harness counts
the heap memory an initialised instance and a saved FMU state hold. Figures are written to
``OUT/fmu.json`` and ``OUT/fmu.txt``. Run: ``python -m fmu.bench --out DIR``.
"""
from __future__ import annotations

import argparse
import subprocess
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np
from fmpy import read_model_description

from .build import FMI_HEADERS, build_model, exporter_hash, find_compiler, select_models
from .files import write_figures
from .frontend import load_package

MODELICA = Path(__file__).resolve().parent.parent / "modelica"
HARNESS = Path(__file__).resolve().parent / "benchmark" / "floor.c"
THETA1, STOP, TOLERANCE = 0.5, 3.0, 1e-8
REPEATS = 7
#: The FMU may cost at most this many times the floor (the wrapper's and generated code's overhead).
TARGET_RATIO = 2.0
MEMORY_INSTANCES = 1000  # enough that allocator rounding averages out
#: The generated right-hand side may cost at most this many times the hand-written one.
RHS_TARGET_RATIO = 1.5
RHS_EVALUATIONS = 2_000_000
ARRAY_NODES = 200
#: The array benchmark: a rod discretised into n thermal nodes (for loop, arrays, a parameter array).
ARRAY_MODEL = """package ArrayBenchmark
  model HeatChain "A chain of n thermal nodes"
    parameter Integer n = {nodes};
    parameter Real k(unit = "1/s") = 50 "Conductance over capacity";
    parameter Real c[n] = fill(1, n) "Relative capacities";
    input Real q(start = 1) "Heat flow into the first node";
    Real T[n](each start = 0, each fixed = true);
    output Real Tend;
  equation
    c[1]*der(T[1]) = k*(T[2] - T[1]) + q;
    for i in 2:n - 1 loop
      c[i]*der(T[i]) = k*(T[i - 1] - 2*T[i] + T[i + 1]);
    end for;
    c[n]*der(T[n]) = k*(T[n - 1] - T[n]);
    Tend = T[n];
  end HeatChain;
end ArrayBenchmark;
"""


def _build_times(work: Path) -> dict[str, float]:
    package = load_package(MODELICA)
    seed = exporter_hash()
    times = {}
    for name in select_models(package):  # what `dipc build` builds: components are not models to export
        for version in (2, 3):
            start = time.perf_counter()
            build_model(package, name, version, work / "fmus", seed, force=True)
            times[f"{name} FMI {version}"] = time.perf_counter() - start
    return times


def array_model_build_seconds(work: Path, nodes: int = ARRAY_NODES) -> dict:
    """Seconds to build the FMI 2 FMU of a chain of ``nodes`` thermal nodes (arrays, a for loop),
    split into the translation (pymoca, CasADi, code generation) and the whole build."""
    from .codegen import write_model_sources
    from .symbolic import explicit_model
    from .variables import variable_table

    folder = work / "array-model" / "ArrayBenchmark"
    folder.mkdir(parents=True)
    (folder / "package.mo").write_text(ARRAY_MODEL.format(nodes=nodes))
    package = load_package(folder)
    start = time.perf_counter()
    model = explicit_model(package, "ArrayBenchmark.HeatChain")
    generated = work / "array-model" / "generated"
    generated.mkdir()
    write_model_sources(model, variable_table(model), "HeatChain", "token", 1e-6, generated)
    translation = time.perf_counter() - start
    start = time.perf_counter()
    build_model(package, "ArrayBenchmark.HeatChain", 2, work / "array-model" / "fmus", exporter_hash(), force=True)
    return {"nodes": nodes, "states": nodes, "translation_seconds": translation,
            "build_seconds": time.perf_counter() - start}


def generated_rhs_against_hand_written(binary: Path) -> dict:
    """The generated right-hand side of the plant against the hand-written C one, both called
    RHS_EVALUATIONS times, interleaved REPEATS times: seconds per call and their ratio."""
    generated, hand_written = [], []
    for _ in range(REPEATS):
        generated.append(_run(binary, "rhs", RHS_EVALUATIONS)[0])
        hand_written.append(_run(binary, "hand-rhs", RHS_EVALUATIONS)[0])
    ratio = _spread([g / h for g, h in zip(generated, hand_written)])
    return {"generated_seconds": _spread(generated), "hand_written_seconds": _spread(hand_written),
            "ratio": ratio, "target_ratio": RHS_TARGET_RATIO, "target_met": ratio["median"] <= RHS_TARGET_RATIO}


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


def _spread(values: list[float]) -> dict:
    return {"median": float(np.median(values)), "min": float(min(values)), "max": float(max(values))}


def _fmu_against_floor(binary: Path, guid: str, step: float, reference: np.ndarray) -> dict:
    """The fmi2DoStep loop and the floor (the same Dormand-Prince on the hand-written RHS), run
    alternately REPEATS times: seconds (median and spread), RHS calls and error of each, ratio."""
    runs = {"fmu": [], "floor": []}
    for _ in range(REPEATS):  # interleaved: a slow spell of the machine hits both alike
        runs["fmu"].append(_run(binary, "fmu", TOLERANCE, step, STOP, THETA1, guid))
        runs["floor"].append(_run(binary, "dp", TOLERANCE, step, STOP, THETA1))
    figures = {}
    for name, results in runs.items():
        figures[name] = {"seconds": _spread([r[0] for r in results]), "rhs_calls": int(results[0][1]),
                         "max_error": float(np.abs(np.array(results[0][2:]) - reference).max())}
    ratios = [f[0] / g[0] for f, g in zip(runs["fmu"], runs["floor"])]
    figures["ratio_fmu_to_floor"] = _spread(ratios)
    figures["target_ratio"] = TARGET_RATIO
    figures["target_met"] = figures["ratio_fmu_to_floor"]["median"] <= TARGET_RATIO
    figures["steps"] = int(round(STOP / step))
    return figures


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
        hand_rhs_seconds = min(_run(binary, "hand-rhs", 2_000_000)[0] for _ in range(REPEATS))
        cs = {label: _fmu_against_floor(binary, guid, step, reference)
              for label, step in (("one doStep over 3 s", STOP), ("doStep every 1 ms", 1e-3))}
        for figures in cs.values():
            figures["physics_floor_seconds"] = hand_rhs_seconds * figures["fmu"]["rhs_calls"]
        instance_bytes, state_bytes = _run(binary, "memory", MEMORY_INSTANCES, guid)
        rhs_comparison = generated_rhs_against_hand_written(binary)
        array_build = array_model_build_seconds(work)
    figures = {
        "build_seconds_per_fmu": build_times,
        "rhs_seconds_per_evaluation": rhs_seconds,
        "hand_written_rhs_seconds_per_evaluation": hand_rhs_seconds,
        "co_simulation": cs,
        "generated_rhs_against_hand_written": rhs_comparison,
        "array_model_build": array_build,
        "heap_bytes_per_instance": instance_bytes, "heap_bytes_per_fmu_state": state_bytes,
        "conditions": {"theta1_rad": THETA1, "stop_s": STOP, "tolerance": TOLERANCE, "repeats_interleaved": REPEATS},
    }
    lines = ["Plant FMU benchmark (inverted, theta1 = 0.5 rad, 3 s, tolerance 1e-8)"]
    lines += [f"  build {name}: {seconds:.2f} s" for name, seconds in build_times.items()]
    lines.append(f"  right-hand side: {rhs_seconds * 1e9:.0f} ns per evaluation generated, "
                 f"{hand_rhs_seconds * 1e9:.0f} ns hand-written")
    ratio = rhs_comparison["ratio"]
    lines.append(f"  generated / hand-written right-hand side: {ratio['median']:.2f} [{ratio['min']:.2f}, "
                 f"{ratio['max']:.2f}] over {REPEATS} interleaved runs of {RHS_EVALUATIONS} calls (target <= "
                 f"{RHS_TARGET_RATIO:g}: {'met' if rhs_comparison['target_met'] else 'NOT MET'})")
    lines.append(f"  build of a {array_build['nodes']}-node array model (FMI 2): {array_build['build_seconds']:.1f} s, "
                 f"of which translation and code generation {array_build['translation_seconds']:.1f} s")
    lines += _co_simulation_lines(cs)
    lines.append(f"  memory: {instance_bytes:.0f} heap bytes per initialised instance, {state_bytes:.0f} per "
                 f"FMU state (glibc's bytes in use, over {MEMORY_INSTANCES} instances)")
    write_figures(out, "fmu", figures, "\n".join(lines))
    return figures


def _co_simulation_lines(cs: dict) -> list[str]:
    lines = []
    for label, v in cs.items():
        lines.append(f"  CS, {label} ({v['steps']} steps, median of {REPEATS} interleaved runs [min, max]):")
        for name, title in (("fmu", "FMU (fmi2DoStep, generated RHS)"),
                            ("floor", "floor (same Dormand-Prince, hand-written RHS)")):
            seconds = v[name]["seconds"]
            lines.append(f"    {title}: {seconds['median'] * 1e3:.3f} ms [{seconds['min'] * 1e3:.3f}, "
                         f"{seconds['max'] * 1e3:.3f}], {seconds['median'] / v['steps'] * 1e6:.2f} us/step, "
                         f"{v[name]['rhs_calls']} RHS calls, error {v[name]['max_error']:.1e}")
        lines.append(f"    physics floor (hand-written RHS x {v['fmu']['rhs_calls']} calls): "
                     f"{v['physics_floor_seconds'] * 1e3:.3f} ms")
        ratio = v["ratio_fmu_to_floor"]
        lines.append(f"    ratio FMU / floor: {ratio['median']:.2f} [{ratio['min']:.2f}, {ratio['max']:.2f}] "
                     f"(target <= {TARGET_RATIO:g}: {'met' if v['target_met'] else 'NOT MET'})")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/bench"))
    run(parser.parse_args(argv).out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
