"""Reading a results directory written by ``dipc validate``.

The directory holds ``results.json`` (check records, provenance and the relative paths of the
trajectory CSVs, plus optional eigenvalues, closed-loop runs and a step-size study). This module
turns it into a :class:`Results` and rejects malformed input with a :class:`ResultsError` that
names the file and the problem, so that ``dipc report`` can exit 2 with a clear message.
"""
from __future__ import annotations

import dataclasses
import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path, PurePath
from typing import Any

import pyarrow

from validation.record_table import read_record_table
from validation.records import CheckRecord, Verdict

RESULTS_FILE = "results.json"
REQUIRED_KEYS = ("records", "provenance", "trajectories")
RECORD_FIELDS = {f.name for f in dataclasses.fields(CheckRecord)}
REQUIRED_RECORD_FIELDS = {f.name for f in dataclasses.fields(CheckRecord)
                          if f.default is dataclasses.MISSING
                          and f.default_factory is dataclasses.MISSING}


class ResultsError(Exception):
    """``results.json`` is missing or malformed; the message names the file and the problem."""


@dataclass(frozen=True)
class Eigenvalues:
    """Open- and closed-loop eigenvalues of one linearisation (complex, 1/s)."""

    label: str
    open_loop: list[complex]
    closed_loop: list[complex]


@dataclass(frozen=True)
class FmuInfo:
    """One FMU of the results, as the report names it.

    Parameters
    ----------
    path : str
        The path the results give (the key of ``provenance.fmus`` and of records'
        ``extra["fmu"]``).
    label : str
        Unique short name: the file name, with its folder where two FMUs share a file name
        (``"fmi3/InvertedDoublePendulum.fmu"``).
    model, fmi_version : str
        From the model description; ``"unknown"`` when the results do not say.
    sha256 : str
    units : dict
        {variable: unit} from the model description.
    """

    path: str
    label: str
    model: str
    fmi_version: str
    sha256: str
    units: dict = field(default_factory=dict)

    @property
    def title(self) -> str:
        """``"fmi2/InvertedDoublePendulum.fmu (FMI 2.0)"``: the file and the FMI version."""
        return f"{self.label} (FMI {self.fmi_version})"


@dataclass(frozen=True)
class StepSizeStudy:
    """Co-simulation error against communication step size, per coupling order."""

    steps: list[float]
    errors: dict[str, list[float]]


@dataclass(frozen=True)
class Results:
    """The content of a results directory.

    Parameters
    ----------
    directory : Path
        The results directory; every relative path below is relative to it.
    records : list of CheckRecord
        All checks, FMU checks and derivation-audit findings alike.
    provenance : dict
        ``fmus`` ({path: sha256}), ``tool_versions``, ``git_commit``, ``date``, ``command``.
    trajectories : dict
        {"<fmu-stem>/<scenario>": CSV path}.
    eigenvalues : list of Eigenvalues
        Empty when ``results.json`` has none.
    closed_loop_runs : dict
        {controller: CSV path}; empty when absent.
    step_size_study : StepSizeStudy or None
    campaign_file : str or None
    campaign_name : str or None
    scenarios : list of dict
        A campaign's scenarios (``id``, ``group``, ``label``, ``verdict``, ``plant``,
        ``controller``, ``values``, ``parameters``, ``metrics``); empty for ``dipc validate``.
    axes : dict
        {group: names of the values that vary within it}.
    """

    directory: Path
    records: list[CheckRecord]
    provenance: dict
    trajectories: dict[str, Path]
    eigenvalues: list[Eigenvalues] = field(default_factory=list)
    closed_loop_runs: dict[str, Path] = field(default_factory=dict)
    step_size_study: StepSizeStudy | None = None
    campaign_file: str | None = None
    campaign_name: str | None = None
    scenarios: list[dict] = field(default_factory=list)
    axes: dict[str, list[str]] = field(default_factory=dict)

    @property
    def results_file(self) -> Path:
        """Path of ``results.json``."""
        return self.directory / RESULTS_FILE

    def fmus(self) -> dict[str, FmuInfo]:
        """{path: FmuInfo} of every FMU in the provenance, in its order."""
        return fmu_infos(self.provenance)


def fmu_infos(provenance: dict) -> dict[str, FmuInfo]:
    """{path: FmuInfo} of the FMUs a results file's provenance lists.

    The model and FMI version come from ``provenance.fmu_descriptions`` (written since the
    reports name them); older results give ``"unknown"``.
    """
    hashes = provenance.get("fmus") or {}
    descriptions = provenance.get("fmu_descriptions") or {}
    names = Counter(PurePath(path).name for path in hashes)
    infos = {}
    for path, digest in hashes.items():
        pure = PurePath(path)
        label = pure.name if names[pure.name] == 1 else f"{pure.parent.name}/{pure.name}"
        description = descriptions.get(path) or {}
        infos[path] = FmuInfo(path, label, str(description.get("model", "unknown")),
                              str(description.get("fmi_version", "unknown")), str(digest),
                              dict(description.get("units") or {}))
    return infos


def _require(condition: bool, path: Path, problem: str) -> None:
    if not condition:
        raise ResultsError(f"{path}: {problem}")


def _record(data: Any, index: int, path: Path) -> CheckRecord:
    where = f"records[{index}]"
    _require(isinstance(data, dict), path, f"{where} is not an object")
    missing = sorted(REQUIRED_RECORD_FIELDS - data.keys())
    _require(not missing, path, f"{where} lacks {', '.join(missing)}")
    verdicts = [v.value for v in Verdict]
    _require(data["verdict"] in verdicts, path,
             f"{where}: verdict {data['verdict']!r} is not one of {', '.join(verdicts)}")
    _require(isinstance(data.get("fmu_check", True), bool), path,
             f"{where}: fmu_check must be true or false")
    _require(isinstance(data.get("extra", {}), dict), path, f"{where}: extra must be an object")
    # Keys a later version of the record may add are ignored rather than refused: the report
    # shows the fields it knows.
    return CheckRecord.from_json({key: value for key, value in data.items() if key in RECORD_FIELDS})


def _path_map(data: Any, key: str, directory: Path, path: Path) -> dict[str, Path]:
    _require(isinstance(data, dict) and all(isinstance(v, str) for v in data.values()), path,
             f"{key!r} must map names to file paths (strings)")
    return {name: directory / relative for name, relative in data.items()}


def _complex_list(data: Any, where: str, path: Path) -> list[complex]:
    _require(isinstance(data, list) and all(isinstance(pair, list) and len(pair) == 2
                                            for pair in data), path,
             f"{where} must be a list of [re, im] pairs")
    try:
        return [complex(float(re), float(im)) for re, im in data]
    except (TypeError, ValueError):
        raise ResultsError(f"{path}: {where} holds a non-numeric [re, im] pair") from None


def _eigenvalues(data: Any, path: Path) -> list[Eigenvalues]:
    _require(isinstance(data, dict), path, "'eigenvalues' must be an object {label: {...}}")
    parsed = []
    for label, loops in data.items():
        _require(isinstance(loops, dict), path, f"eigenvalues[{label!r}] must be an object")
        parsed.append(Eigenvalues(
            label,
            _complex_list(loops.get("open_loop", []), f"eigenvalues[{label!r}].open_loop", path),
            _complex_list(loops.get("closed_loop", []), f"eigenvalues[{label!r}].closed_loop", path)))
    return parsed


def _step_size_study(data: Any, path: Path) -> StepSizeStudy:
    _require(isinstance(data, dict) and isinstance(data.get("steps"), list)
             and isinstance(data.get("errors"), dict), path,
             "'step_size_study' must be {\"steps\": [...], \"errors\": {order: [...]}}")
    steps = data["steps"]
    for order, errors in data["errors"].items():
        _require(isinstance(errors, list) and len(errors) == len(steps), path,
                 f"step_size_study.errors[{order!r}] must list one error per step "
                 f"({len(steps)} steps)")
    try:
        return StepSizeStudy([float(s) for s in steps],
                             {order: [float(e) for e in errors]
                              for order, errors in data["errors"].items()})
    except (TypeError, ValueError):
        raise ResultsError(f"{path}: step_size_study holds a non-numeric value") from None


def load_results(directory: Path | str) -> Results:
    """Read and check ``DIRECTORY/results.json``.

    Parameters
    ----------
    directory : Path or str
        A results directory written by ``dipc validate``.

    Returns
    -------
    Results

    Raises
    ------
    ResultsError
        When the file is missing, is not JSON, or lacks or mistypes a key; the message names
        the file and the problem. Missing trajectory CSVs are not an error here: the report
        shows them as missing.
    """
    directory = Path(directory)
    path = directory / RESULTS_FILE
    _require(path.is_file(), path, "file not found (run `dipc validate` first)")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ResultsError(f"{path}: not valid JSON ({error})") from None
    except OSError as error:  # exists but cannot be read: not a failure to write the report
        raise ResultsError(f"{path}: cannot read it ({error.strerror})") from None
    _require(isinstance(data, dict), path, "top level must be an object")
    missing = [key for key in REQUIRED_KEYS if key not in data]
    _require(not missing, path, f"missing key(s) {', '.join(map(repr, missing))}")
    _require(isinstance(data["records"], list), path, "'records' must be a list")
    _require(isinstance(data["provenance"], dict), path, "'provenance' must be an object")
    campaign_file = data.get("campaign_file")
    _require(campaign_file is None or isinstance(campaign_file, str), path,
             "'campaign_file' must be a path (string)")
    study = data.get("step_size_study")
    scenarios, axes = data.get("scenarios", []), data.get("axes", {})
    _require(isinstance(scenarios, list) and all(isinstance(row, dict) for row in scenarios), path,
             "'scenarios' must be a list of objects")
    _require(isinstance(axes, dict), path, "'axes' must be an object {group: [value names]}")
    return Results(
        directory=directory,
        records=_records(data, directory, path),
        provenance=data["provenance"],
        trajectories=_path_map(data["trajectories"], "trajectories", directory, path),
        eigenvalues=_eigenvalues(data.get("eigenvalues", {}), path),
        closed_loop_runs=_path_map(data.get("closed_loop_runs", {}), "closed_loop_runs",
                                   directory, path),
        step_size_study=None if study is None else _step_size_study(study, path),
        campaign_file=campaign_file, campaign_name=data.get("campaign_name"),
        scenarios=scenarios, axes=axes)


def _records(data: dict, directory: Path, path: Path) -> list[CheckRecord]:
    """The inline records, then those of ``records_file`` (a campaign's Parquet table)."""
    records = [_record(record, index, path) for index, record in enumerate(data["records"])]
    table = data.get("records_file")
    if table is None:
        return records
    _require(isinstance(table, str), path, "'records_file' must be a path (string)")
    try:
        for index, record in enumerate(read_record_table(directory / table), start=len(records)):
            records.append(_record(record, index, directory / table))
    except (OSError, pyarrow.ArrowException) as error:
        raise ResultsError(f"{directory / table}: unreadable record table ({error})") from None
    return records
