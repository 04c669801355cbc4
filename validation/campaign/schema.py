"""The checking of a campaign file's tables: each value against its key's type and rules.

One pass over the whole file collects every problem with its key path (``scenarios[0].parameters.m3[0]``)
in a :class:`_Problems` list, so that a file with many mistakes is reported once, whole. The FMUs named
by ``[plants.X]`` and ``[controllers.X]`` are opened here, so that variable names are checked at load.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

from cosim.config import DisturbanceKind
from cosim.controllers.native import native_design
from fmu.archive import FmuFileError, check_fmu
from fmu.files import sha256_of
from validation.conventions import CONFIGURATIONS, DEFAULT_DOCUMENT, map_path_for
from validation.campaign.definition import COSIM_CHECKS, DerivationFile, FmuFile, TOLERANCES, TRUTH_CHECKS


class _Problems:
    """Problems found so far, each prefixed with the file name and the key path."""

    def __init__(self, file_name: str):
        self.file_name, self.items = file_name, []

    def add(self, where: str, message: str) -> None:
        self.items.append(f"{self.file_name}: {where}: {message}" if where else f"{self.file_name}: {message}")


def _describe(value: Any) -> str:
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, bool):
        return str(value).lower()
    return repr(value)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _join(where: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{where}[{key}]"
    return f"{where}.{key}" if where else key


def _table(value: Any, where: str, known: tuple[str, ...], problems: _Problems,
           required: tuple[str, ...] = ()) -> dict:
    """``value`` as a table with only ``known`` keys; report anything else (returns {} if not a table)."""
    if not isinstance(value, dict):
        problems.add(where, f"expected a table, got {_describe(value)}")
        return {}
    for key in value:
        if key not in known:
            problems.add(_join(where, key), f"unknown key (known: {', '.join(known)})")
    for key in required:
        if key not in value:
            problems.add(_join(where, key), "missing (required)")
    return {k: v for k, v in value.items() if k in known}


def _number(value: Any, where: str, problems: _Problems, positive: bool = False) -> float | None:
    if not _is_number(value):
        problems.add(where, f"expected a number, got {_describe(value)}")
        return None
    if positive and not value > 0:
        problems.add(where, f"expected a positive number, got {value!r}")
        return None
    return float(value)


def _string(value: Any, where: str, problems: _Problems, choices: tuple[str, ...] = ()) -> str | None:
    if not isinstance(value, str):
        problems.add(where, f"expected a string, got {_describe(value)}")
        return None
    if choices and value not in choices:
        problems.add(where, f"expected one of {', '.join(choices)}, got {_describe(value)}")
        return None
    return value


def _string_list(value: Any, where: str, problems: _Problems, choices: tuple[str, ...] = ()) -> list[str]:
    """A string or a list of strings, as a list of the valid ones."""
    values = value if isinstance(value, list) else [value]
    checked = [_string(item, _join(where, i) if isinstance(value, list) else where, problems, choices)
               for i, item in enumerate(values)]
    return [item for item in checked if item is not None]


def _value_axes(value: Any, where: str, problems: _Problems, allow_lists: bool = True) -> dict[str, list[float]]:
    """A table of name = number (or list of numbers), as name -> list of values."""
    if not isinstance(value, dict):
        problems.add(where, f"expected a table of name = number, got {_describe(value)}")
        return {}
    axes = {}
    for name, entry in value.items():
        entry_where = _join(where, name)
        if allow_lists and isinstance(entry, list):
            if not entry:
                problems.add(entry_where, "expected a non-empty list of numbers")
            numbers = [_number(item, _join(entry_where, i), problems) for i, item in enumerate(entry)]
            if entry and all(n is not None for n in numbers):
                axes[name] = numbers
        else:
            number = _number(entry, entry_where, problems)
            if number is not None:
                axes[name] = [number]
    return axes


def _check_names(values: Mapping[str, list[float]], variables: Mapping[str, Any] | None, where: str, what: str,
                 problems: _Problems) -> None:
    """Report names an FMU does not have, and values it cannot take: outside the variable's
    ``[min, max]``, or a variable that cannot be set (a constant, a calculated parameter), as
    ``dipc simulate --set`` does. ``variables`` maps each name the FMU accepts to its model
    variable (None for a native controller's design parameter, which is not one); None when the
    FMU could not be read. A list's values are reported by index."""
    from cosim.system_checks import settable_problem

    if variables is None:
        return
    for name, entries in values.items():
        if name not in variables:
            problems.add(_join(where, name), f"the {what} FMU has no variable {name!r}")
            continue
        variable = variables[name]
        for index, value in enumerate(entries if variable is not None else ()):
            problem = settable_problem(variable, value)
            if problem:
                entry_where = _join(_join(where, name), index) if len(entries) > 1 else _join(where, name)
                problems.add(entry_where, f"the {what} FMU's {name} {problem}")


@dataclass
class _FmuEntry:
    """A plant or controller table, checked."""

    file: FmuFile | None  # None when the file is missing or unusable
    #: Name -> model variable of the FMU (None for a native controller's design parameter);
    #: None when the FMU could not be read.
    variables: dict[str, Any] | None
    settings: dict


def _fmu_entry(name: str, data: Any, where: str, base: Path, known: tuple[str, ...],
               problems: _Problems) -> _FmuEntry:
    """Check a ``[plants.X]`` or ``[controllers.X]`` table and the FMU it names."""
    table = _table(data, where, known, problems, required=("fmu",))
    entry = _FmuEntry(None, None, table)
    path_text = _string(table["fmu"], _join(where, "fmu"), problems) if "fmu" in table else None
    if path_text is None:
        return entry
    path = (base / path_text).resolve()
    try:
        description = check_fmu(path)
    except FileNotFoundError:
        problems.add(_join(where, "fmu"), f"file not found: {path}")
        return entry
    except FmuFileError as error:
        problems.add(_join(where, "fmu"), error.problem)
        return entry
    entry.file = FmuFile(name, path, sha256_of(path))
    entry.variables = {v.name: v for v in description.modelVariables}
    design = native_design(path)
    if design is not None:  # the runner designs its gains from these, as dipc simulate --set does
        entry.variables |= {parameter: None for parameter, _ in design.defaults if parameter not in entry.variables}
    return entry


CAMPAIGN_KEYS = ("name", "fmu_directory", "time_limit", "trajectory_format", "derivation")
TOP_LEVEL_KEYS = ("campaign", "plants", "controllers", "tolerances", "scenarios")
PLANT_KEYS = ("fmu", "configuration", "name_map")
CONTROLLER_KEYS = ("fmu", "parameters", "settles")
GROUP_KEYS = ("name", "checks", "plants", "controllers", "stop_time", "step_size", "order", "parameters",
              "initial", "controller_parameters", "inputs", "step_input", "disturbances", "saturations",
              "noise", "steps", "tolerances", "cases")
CASE_KEYS = ("name", "parameters", "initial", "controller_parameters", "inputs")


#: Keys of a group whose tables hold values that may be lists (cross product) -> scenario field.
AXIS_KEYS = {"parameters": "parameters", "initial": "initial_state",
             "controller_parameters": "controller_parameters", "inputs": "inputs"}


def _derivation(settings: dict, folder: Path, problems: _Problems) -> DerivationFile | None:
    """``[campaign] derivation`` (relative to the campaign's folder; default: the suite's document)."""
    path = DEFAULT_DOCUMENT
    if "derivation" in settings:
        given = _string(settings["derivation"], "campaign.derivation", problems)
        if given is None:
            return None
        path = (folder / given).resolve()
        if not path.is_file():
            problems.add("campaign.derivation", f"file not found: {path}")
            return None
    return DerivationFile(path, sha256_of(path), sha256_of(map_path_for(path)))


def _fmu_tables(data: Any, where: str, base: Path, known: tuple[str, ...], problems: _Problems,
                file_folder: Path) -> dict[str, _FmuEntry]:
    if not isinstance(data, dict):
        problems.add(where, f"expected a table of named FMUs, got {_describe(data)}")
        return {}
    entries = {}
    for name, table in data.items():
        entry_where = _join(where, name)
        entry = entries[name] = _fmu_entry(name, table, entry_where, base, known, problems)
        settings = entry.settings
        if "configuration" in settings:
            _string(settings["configuration"], _join(entry_where, "configuration"), problems, CONFIGURATIONS)
        if "name_map" in settings:
            _name_map(settings, entry_where, file_folder, problems)
        if "settles" in settings and not isinstance(settings["settles"], bool):
            problems.add(_join(entry_where, "settles"), f"expected true or false, got {_describe(settings['settles'])}")
        if "parameters" in settings:
            values = _value_axes(settings["parameters"], _join(entry_where, "parameters"), problems,
                                 allow_lists=False)
            _check_names(values, entry.variables, _join(entry_where, "parameters"), "controller", problems)
            settings["parameters"] = {k: v[0] for k, v in values.items()}
    return entries


def _name_map(settings: dict, where: str, file_folder: Path, problems: _Problems) -> None:
    """Resolve and check the plant's name map file in place (its own problems are reported here)."""
    from cosim.name_map import NameMapError
    from validation.namemap import load_plant_name_map

    text = _string(settings["name_map"], _join(where, "name_map"), problems)
    if text is None:
        settings.pop("name_map")
        return
    resolved = (file_folder / text).resolve()
    settings["name_map"] = str(resolved)
    if not resolved.is_file():
        problems.add(_join(where, "name_map"), f"file not found: {resolved}")
        return
    try:
        load_plant_name_map(resolved)
    except NameMapError as error:
        for problem in error.problems:
            problems.add(_join(where, "name_map"), problem)


def _tolerances(data: Any, where: str, problems: _Problems) -> dict[str, float]:
    values = _value_axes(data, where, problems, allow_lists=False)
    for name in values:
        if name not in TOLERANCES:
            problems.add(_join(where, name), f"no tolerance to set (settable: {', '.join(TOLERANCES)}; the "
                                             "other checks use validation.fmu_checks' documented ones)")
        elif not values[name][0] > 0:  # a bound no difference can be below: every check would fail
            problems.add(_join(where, name), f"expected a positive number, got {values[name][0]!r}")
    return {name: value[0] for name, value in values.items() if name in TOLERANCES and value[0] > 0}


def _steps(group: dict, checks: list[str], where: str, problems: _Problems) -> tuple[float, ...]:
    """The communication steps of a step-size study, s."""
    steps = group.get("steps", [])
    if not isinstance(steps, list):
        problems.add(_join(where, "steps"), f"expected a list of numbers, got {_describe(steps)}")
        return ()
    checked = [_number(value, _join(_join(where, "steps"), index), problems, positive=True)
               for index, value in enumerate(steps)]
    if "step_size_study" in checks and len(steps) < 2:
        problems.add(_join(where, "steps"), "step_size_study needs at least two communication steps")
    return tuple(value for value in checked if value is not None)


def _require_applicable(group: dict, checks: list[str], where: str, problems: _Problems) -> None:
    """Report settings that none of the group's checks uses (they would be silently ignored)."""
    cosimulates = any(c in COSIM_CHECKS for c in checks)
    for key in ("controllers", "controller_parameters", "order", "disturbances", "saturations", "noise"):
        if key in group and not cosimulates:
            problems.add(_join(where, key), f"applies to {' and '.join(COSIM_CHECKS)} only, not to {checks}")
    if "step_input" in group and not any(c in TRUTH_CHECKS for c in checks):
        problems.add(_join(where, "step_input"), "applies to the truth checks only (use disturbances in "
                                                 "closed_loop)")
    if "steps" in group and "step_size_study" not in checks:
        problems.add(_join(where, "steps"), "applies to step_size_study only")


def _plant_variables(entry: _FmuEntry) -> dict[str, Any] | None:
    """The names a plant accepts: its FMU variables, or the suite's names through a name map."""
    if entry.variables is None or "name_map" in entry.settings:
        return None  # a name map translates the suite's names; fmu_checks reports what is missing
    return entry.variables


def _cases(data: Any, where: str, problems: _Problems) -> list[dict]:
    """Explicit combinations: each case's tables of single numbers."""
    if not isinstance(data, list) or not data:
        problems.add(where, f"expected a non-empty list of tables, got {_describe(data)}")
        return [{}]
    cases = []
    for index, case in enumerate(data):
        case_where = _join(where, index)
        table = _table(case, case_where, CASE_KEYS, problems)
        checked = {key: {k: v[0] for k, v in _value_axes(table[key], _join(case_where, key), problems,
                                                          allow_lists=False).items()}
                   for key in AXIS_KEYS if key in table}
        if "name" in table:
            case_name = _string(table["name"], _join(case_where, "name"), problems)
            if case_name is not None:
                checked["name"] = case_name
        cases.append(checked)
    return cases


def _require_context(checks: list[str], plant_names: list[str], controller_names: list[str],
                     plants: dict[str, _FmuEntry], where: str, problems: _Problems) -> None:
    """Report checks that lack what they run on."""
    needs_plant = [c for c in checks if c != "audit"]
    if needs_plant and not plant_names:
        problems.add(_join(where, "plants"), f"checks {needs_plant} need at least one plant")
    if "audit" in checks and plant_names and len(checks) == 1:
        problems.add(_join(where, "plants"), "the audit checks the hand derivation, not a plant: drop plants")
    if "step_size_study" in checks and not controller_names:
        problems.add(_join(where, "controllers"), "step_size_study needs at least one controller")
    truth_checks = [c for c in checks if c in TRUTH_CHECKS]
    for plant in plant_names:
        if truth_checks and plant in plants and "configuration" not in plants[plant].settings:
            problems.add(_join(_join("plants", plant), "configuration"),
                         f"missing: checks {truth_checks} compare with the truth of a configuration")


def _modifiers(group: dict, where: str, problems: _Problems) -> dict:
    """Step input, disturbances, saturations and noise of a group, checked."""
    modifiers: dict[str, Any] = {}
    if "step_input" in group:
        step_where = _join(where, "step_input")
        table = _table(group["step_input"], step_where, ("time", "before", "after"), problems, required=("time",))
        time = _number(table.get("time", 0.0), _join(step_where, "time"), problems)
        modifiers["step_input"] = {
            "time": time,
            **{side: {k: v[0] for k, v in _value_axes(table.get(side, {}), _join(step_where, side), problems,
                                                      allow_lists=False).items()}
               for side in ("before", "after")}}
    modifiers["disturbances"] = tuple(_list_of_tables(
        group.get("disturbances", []), _join(where, "disturbances"), problems,
        {"target": _signal, "time": _number, "magnitude": _number,
         "kind": lambda v, w, p: _string(v, w, p, tuple(k.value for k in DisturbanceKind))},
        required=("target", "time", "magnitude")))
    modifiers["saturations"] = tuple(_list_of_tables(
        group.get("saturations", []), _join(where, "saturations"), problems,
        {"target": _signal, "lower": _number, "upper": _number}, required=("target", "lower", "upper")))
    if "noise" in group:
        noise_where = _join(where, "noise")
        table = _table(group["noise"], noise_where, ("seed", "standard_deviations"), problems,
                       required=("standard_deviations",))
        seed = table.get("seed", 0)
        if not isinstance(seed, int) or isinstance(seed, bool):
            problems.add(_join(noise_where, "seed"), f"expected an integer, got {_describe(seed)}")
        deviations = _value_axes(table.get("standard_deviations", {}), _join(noise_where, "standard_deviations"),
                                 problems, allow_lists=False)
        for signal in deviations:
            _signal(signal, _join(_join(noise_where, "standard_deviations"), signal), problems)
        modifiers["noise"] = {"seed": seed, "standard_deviations": {k: v[0] for k, v in deviations.items()}}
    return modifiers


def _signal(value: Any, where: str, problems: _Problems) -> str | None:
    text = _string(value, where, problems)
    if text is not None and text.partition(".")[0] not in ("plant", "controller"):
        problems.add(where, f"expected 'plant.<variable>' or 'controller.<variable>', got {_describe(text)}")
        return None
    return text


def _list_of_tables(data: Any, where: str, problems: _Problems,
                    fields: Mapping[str, Callable], required: tuple[str, ...]) -> list[dict]:
    if not isinstance(data, list):
        problems.add(where, f"expected a list of tables, got {_describe(data)}")
        return []
    entries = []
    for index, item in enumerate(data):
        item_where = _join(where, index)
        table = _table(item, item_where, tuple(fields), problems, required=required)
        entries.append({key: fields[key](value, _join(item_where, key), problems) for key, value in table.items()})
    return entries
