"""Calling the compiler (:func:`fmu.build.build_models`) for the library runners, in a child process.

Keyword arguments for ``build_models`` pass through unchanged (``build_options``), so a runner
works on today's front end and on one that takes e.g. ``front_end="rumoca"``.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from .isolation import Failure, describe_exception, run_isolated

#: Name of the stand-in package the runners build from: ``build_models`` wants a folder of the
#: user's own Modelica beside the libraries, and the suite's DIPC package must not take part.
HOST_PACKAGE = "LibrarySuiteHost"


@dataclass(frozen=True)
class BuildOutcome:
    """What a build call made: ``built[model][fmi_version]`` is the FMU's path; ``failures[model]``
    the reason a model did not build; ``seconds`` the call's wall time."""

    built: dict[str, dict[int, str]] = field(default_factory=dict)
    failures: dict[str, Failure] = field(default_factory=dict)
    seconds: float = 0.0


def host_folder(work_dir: Path) -> Path:
    """A folder holding only an empty package :data:`HOST_PACKAGE`, to pass as ``build_models``'
    own Modelica folder when every model comes from a library."""
    folder = Path(work_dir) / "host"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{HOST_PACKAGE}.mo"
    text = (f'package {HOST_PACKAGE} "Stand-in: the models come from the libraries"\n'
            f"end {HOST_PACKAGE};\n")
    if not path.exists() or path.read_text() != text:
        path.write_text(text)
    return folder


def build_in_this_process(modelica_folder: str, out_dir: str, model_names: list[str], libraries: list[str],
                          build_options: dict) -> BuildOutcome:
    """One ``build_models`` call (forced, so every model is really built and timed) as a
    :class:`BuildOutcome` of plain data."""
    from fmu.build import build_models

    started = time.perf_counter()
    report = build_models(modelica_folder, out_dir, model_names, force=True, libraries=libraries, **build_options)
    seconds = time.perf_counter() - started
    built: dict[str, dict[int, str]] = {}
    for fmu in report.built:
        built.setdefault(fmu.model_name, {})[fmu.fmi_version] = str(fmu.path)
    failures = {failure.model_name: describe_exception(failure.error) for failure in report.failures}
    return BuildOutcome(built, failures, seconds)


def build_isolated(modelica_folder: Path, out_dir: Path, model_names: list[str], libraries: list[Path],
                   build_options: dict, time_limit_s: float) -> tuple[BuildOutcome, Failure | None]:
    """:func:`build_in_this_process` in a child process with a time limit.

    Returns the outcome and, when the call as a whole failed (it raised, crashed or passed its
    limit), that failure; the outcome then lists the FMUs the call had written before it stopped
    (a model whose FMI 2 and 3 files are both newer than the call's start) and every other model
    fails with the call's failure.
    """
    started = time.time()
    result = run_isolated(build_in_this_process,
                          (str(modelica_folder), str(out_dir), list(model_names), [str(path) for path in libraries],
                           dict(build_options)), time_limit_s)
    if result.failure is None:
        return result.value, None
    built: dict[str, dict[int, str]] = {}
    for name in model_names:
        paths = {version: Path(out_dir) / f"fmi{version}" / f"{name.split('.')[-1]}.fmu" for version in (2, 3)}
        if all(path.exists() and path.stat().st_mtime >= started for path in paths.values()):
            built[name] = {version: str(path) for version, path in paths.items()}
    failures = {name: result.failure for name in model_names if name not in built}
    return BuildOutcome(built, failures, result.seconds), result.failure
