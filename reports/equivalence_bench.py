"""Benchmark of ``dipc equiv``: ``python -m reports.equivalence_bench --out DIR``.

Wall time of the whole command, as a CI job runs it (a fresh process: interpreter start-up and
imports included, the JUnit file written), for

- two Reference-FMU builds of VanDerPol (FMI 2 and FMI 3, from ``../shared/reference-fmus``
  beside the repository): the derived scenarios and the linearisation of any model (target
  :data:`TARGET_VANDERPOL_SECONDS`);
- the suite's two DIPC plants (FMI 2 and FMI 3 builds of InvertedDoublePendulum): the DIPC
  scenarios, their invariants and, new with the comparison of any model, the interface and the
  choice of the scenarios; of that part its own time in-process, which is all a DIPC comparison
  pays more than before.

Each command runs ``--repeats`` times, interleaved, after one untimed run; the figures are the
minimum, median and maximum (other load on the 2 shared cores only slows a run down, so the
minimum is the code's own figure, the spread shows the load). Writes ``DIR/equivalence.json``
and ``DIR/equivalence.txt``.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from cosim.bench import spread, spread_text
from fmu.files import write_figures

REPO = Path(__file__).resolve().parents[1]
REFERENCE_FMUS = REPO.parent / "shared" / "reference-fmus"
#: Issue 21: `dipc equiv` of two Reference-FMU VanDerPol FMUs within 2 s of wall time.
TARGET_VANDERPOL_SECONDS = 2.0


def command_seconds(first: Path, second: Path, junit: Path) -> float:
    """Wall time of ``dipc equiv first second`` in a fresh process; raises if it cannot compare."""
    dipc = Path(sys.executable).parent / "dipc"
    started = time.perf_counter()
    completed = subprocess.run([str(dipc), "equiv", str(first), str(second), "--junit", str(junit)],
                               capture_output=True, text=True)
    elapsed = time.perf_counter() - started
    if completed.returncode not in (0, 1):
        raise RuntimeError(f"dipc equiv {first} {second} exited {completed.returncode}: {completed.stderr}")
    return elapsed


def added_dipc_seconds(first: Path, second: Path) -> float:
    """In-process time of what a DIPC comparison does beyond the DIPC checks: choosing the
    scenarios and comparing the interfaces."""
    from fmu.archive import check_fmu
    from reports.equivalence_command import _scenario_mode
    from validation.interface import compare_interfaces, interface_of

    started = time.perf_counter()
    _scenario_mode("auto", [first, second], None)
    compare_interfaces(interface_of(check_fmu(first)), interface_of(check_fmu(second)))
    return time.perf_counter() - started


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m reports.equivalence_bench", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="folder for equivalence.json and equivalence.txt")
    parser.add_argument("--fmus", type=Path, default=Path("build/fmus"), help="plant FMU folder (dipc build --out)")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per command, interleaved")
    args = parser.parse_args(argv)
    pairs = {"Reference-FMUs VanDerPol, FMI 2 against FMI 3":
             (REFERENCE_FMUS / "fmi2" / "VanDerPol.fmu", REFERENCE_FMUS / "fmi3" / "VanDerPol.fmu"),
             "DIPC plant InvertedDoublePendulum, FMI 2 against FMI 3":
             (args.fmus / "fmi2" / "InvertedDoublePendulum.fmu", args.fmus / "fmi3" / "InvertedDoublePendulum.fmu")}
    missing = [str(path) for pair in pairs.values() for path in pair if not path.is_file()]
    if missing:
        print(f"equivalence bench: missing FMUs: {', '.join(missing)} (run `make build`; the Reference-FMUs "
              f"belong in {REFERENCE_FMUS})", file=sys.stderr)
        return 2
    times: dict[str, list[float]] = {label: [] for label in pairs}
    with tempfile.TemporaryDirectory(prefix="dipc-equiv-bench-") as folder:
        junit = Path(folder) / "junit.xml"
        for first, second in pairs.values():  # untimed: the first run also pays for a cold disk cache
            command_seconds(first, second, junit)
        for _ in range(args.repeats):
            for label, (first, second) in pairs.items():
                times[label].append(command_seconds(first, second, junit))
    dipc_pair = pairs["DIPC plant InvertedDoublePendulum, FMI 2 against FMI 3"]
    added_dipc_seconds(*dipc_pair)  # untimed: the imports
    added = spread([added_dipc_seconds(*dipc_pair) for _ in range(args.repeats)])
    figures = {"cpu_count": os.cpu_count(), "load_average": os.getloadavg(), "repeats": args.repeats,
               "command_seconds": {label: spread(values) for label, values in times.items()},
               "dipc_added_seconds": added,
               "targets": {"vanderpol_seconds": TARGET_VANDERPOL_SECONDS}}
    vanderpol = figures["command_seconds"]["Reference-FMUs VanDerPol, FMI 2 against FMI 3"]
    figures["targets_met"] = {"vanderpol_seconds": vanderpol["median"] <= TARGET_VANDERPOL_SECONDS}
    lines = [f"dipc equiv, whole command in a fresh process; {args.repeats} runs each, interleaved; "
             f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}"]
    for label, values in figures["command_seconds"].items():
        lines.append(f"  {label}: {spread_text(values)}")
    lines.append(f"  VanDerPol target <= {TARGET_VANDERPOL_SECONDS:g} s (the median): "
                 f"{'met' if figures['targets_met']['vanderpol_seconds'] else 'NOT met'}")
    lines.append(f"  DIPC comparison's added part (scenario choice and interface, in-process): "
                 f"{spread_text(added, 1e3, ' ms', 1)}")
    write_figures(args.out, "equivalence", figures, "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
