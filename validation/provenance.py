"""Where a result came from: tool versions, the suite's git commit, the date, FMU hashes."""
from __future__ import annotations

import platform
import subprocess
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

from fmu.files import sha256_of

REPOSITORY = Path(__file__).resolve().parents[1]
TOOL_DISTRIBUTIONS = ("dipc-suite", "fmpy", "numpy", "scipy", "sympy", "casadi", "pymoca", "pythonfmu")


def tool_versions() -> dict[str, str | None]:
    """Python's version and those of the suite's main libraries (None when not installed)."""
    versions: dict[str, str | None] = {"python": platform.python_version()}
    for distribution in TOOL_DISTRIBUTIONS:
        try:
            versions[distribution] = metadata.version(distribution)
        except metadata.PackageNotFoundError:
            versions[distribution] = None
    return versions


def git_commit() -> str | None:
    """The suite's checked-out commit, or None outside a git work tree."""
    try:
        completed = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPOSITORY, capture_output=True,
                                   text=True, timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return completed.stdout.strip()


def fmu_description(path: Path) -> dict:
    """What a report says of an FMU: its model, FMI version and the unit of each variable.

    Returns
    -------
    dict
        ``{"model": str, "fmi_version": str, "units": {variable: unit}}``; for a file whose
        model description cannot be read, ``{"problem": why}`` (the report names it).
    """
    from fmpy import read_model_description  # fmpy loads only for the results that need it

    try:
        description = read_model_description(str(path))
    except Exception as error:  # fmpy raises lxml errors and bare Exceptions for unreadable XML
        return {"problem": f"model description unreadable: {error}"}
    units = {}
    for variable in description.modelVariables:
        unit = variable.unit or (variable.declaredType.unit if variable.declaredType else None)
        if unit:
            units[variable.name] = unit
    return {"model": description.modelName, "fmi_version": description.fmiVersion, "units": units}


def provenance(fmus: list[Path], command: list[str], **extra) -> dict:
    """The provenance block of a results file: FMU hashes and descriptions, versions, commit,
    date, command."""
    return {
        "fmus": {str(path): sha256_of(path) for path in fmus},
        "fmu_descriptions": {str(path): fmu_description(path) for path in fmus},
        "tool_versions": tool_versions(),
        "git_commit": git_commit(),
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "command": command,
        **extra,
    }
