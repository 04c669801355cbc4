"""Start-up of the ``dipc`` command, as a user runs it: ``python -m reports.bench --out DIR``.

Each case is a whole process, timed by wall clock from spawn to exit: the bare interpreter
(``python -c pass``, the floor), ``dipc --help``, each command's ``--help``, and ``dipc simulate``
of a 10 s closed loop at 1 ms (the suite's plant with the Python LQR controller, from the FMUs
``dipc build`` wrote into ``--fmus``). Cases are interleaved over ``--repeats`` rounds, the median
and the spread reported. For each case the libraries it loads that only the compiler or the truth
need (sympy, pymoca, CasADi) are listed, from ``sys.modules`` of a run whose handler runs in the
same process. Targets (issue 16): ``dipc --help`` <= 0.3 s; no help and no simulate loads those
libraries.

Writes ``DIR/startup.json`` and ``DIR/startup.txt``.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fmu.files import write_figures

REPOSITORY = Path(__file__).resolve().parents[1]
HEAVY = ("sympy", "pymoca", "casadi")
HELP_TARGET = 0.3  # s
#: Runs ``dipc`` with its handler in this process (no isolated child, whose imports the parent
#: never sees) and prints the heavy libraries loaded.
LOADED = """
import sys
import reports.isolation as isolation
isolation.run_isolated = lambda command, handler, args, time_limit=None: handler(args)
from reports.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
print("heavy:" + ",".join(sorted({m.split(".")[0] for m in sys.modules} & set(%r))))
""" % (HEAVY,)


def _cases(fmus: Path, out: Path) -> dict[str, list[str]]:
    simulate = ["simulate", "--plant", str(fmus / "fmi2" / "InvertedDoublePendulum.fmu"),
                "--controller", str(fmus / "controllers" / "LqrController.fmu"), "--set", "plant.theta1=0.1",
                "--stop", "10", "--step", "1e-3", "--out", str(out / "run.csv")]
    cases = {"python -c pass": ["-c", "pass"], "dipc --help": ["-m", "reports.cli", "--help"]}
    for command in ("build", "simulate", "validate", "report", "campaign", "equiv", "reference"):
        cases[f"dipc {command} --help"] = ["-m", "reports.cli", command, "--help"]
    cases["dipc simulate (10 s LQR loop, 1 ms)"] = ["-m", "reports.cli", *simulate]
    return cases


def _run(arguments: list[str]) -> float:
    started = time.perf_counter()
    subprocess.run([sys.executable, *arguments], cwd=REPOSITORY, check=True, capture_output=True,
                   env={"PYTHONPATH": str(REPOSITORY), "PATH": "/usr/bin:/bin"})
    return time.perf_counter() - started


def _loaded(arguments: list[str]) -> list[str]:
    if arguments[:2] != ["-m", "reports.cli"]:
        return []
    run = subprocess.run([sys.executable, "-c", LOADED, *arguments[2:]], cwd=REPOSITORY, check=True,
                         capture_output=True, text=True, env={"PYTHONPATH": str(REPOSITORY), "PATH": "/usr/bin:/bin"})
    marked = [line for line in run.stdout.splitlines() if line.startswith("heavy:")]
    return [name for name in marked[-1].removeprefix("heavy:").split(",") if name]


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; write the figures; return 1 when a target is missed."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/bench"))
    parser.add_argument("--fmus", type=Path, default=REPOSITORY / "build" / "fmus")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="dipc-bench-startup-") as scratch:
        cases = _cases(args.fmus, Path(scratch))
        times = {name: [] for name in cases}
        for _ in range(args.repeats):
            for name, arguments in cases.items():
                times[name].append(_run(arguments))
        loaded = {name: _loaded(arguments) for name, arguments in cases.items()}
    floor = statistics.median(times["python -c pass"])
    figures = {name: {"median_s": statistics.median(values), "min_s": min(values), "max_s": max(values),
                      "over_interpreter": statistics.median(values) / floor, "heavy_libraries_loaded": loaded[name]}
               for name, values in times.items()}
    help_median = figures["dipc --help"]["median_s"]
    heavy = {name: f["heavy_libraries_loaded"] for name, f in figures.items() if f["heavy_libraries_loaded"]}
    met = help_median <= HELP_TARGET and not heavy
    lines = [f"dipc start-up, {args.repeats} interleaved rounds (wall time of the whole process)", "",
             f"{'case':44} {'median s':>9} {'min':>7} {'max':>7} {'x python':>9}  heavy libraries"]
    for name, f in figures.items():
        lines.append(f"{name:44} {f['median_s']:9.3f} {f['min_s']:7.3f} {f['max_s']:7.3f} "
                     f"{f['over_interpreter']:9.1f}  {', '.join(f['heavy_libraries_loaded']) or '-'}")
    lines += ["", f"target dipc --help <= {HELP_TARGET:g} s: {help_median:.3f} s "
                  f"({'met' if help_median <= HELP_TARGET else 'MISSED'}); sympy/pymoca/CasADi loaded by: "
                  f"{', '.join(heavy) or 'none'}"]
    write_figures(args.out, "startup", {"cases": figures, "targets_met": met}, "\n".join(lines))
    return 0 if met else 1


if __name__ == "__main__":
    sys.exit(main())
