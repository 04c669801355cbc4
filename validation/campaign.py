"""Campaign files: many scenarios of checks, described in one TOML file.

A campaign names the FMUs (plants and controllers), then lists *groups* of scenarios. Each
group says which checks to run and on which plants and controllers; its parameter values,
initial states, controller parameters and inputs may be single numbers or lists, and every list
multiplies the group (cross product). ``cases`` lists explicit combinations instead. Loading
checks the whole file and raises one :class:`CampaignError` listing every problem with its
location; expansion gives each scenario a stable id, the hash of its canonical definition
(FMUs by content, not by path), so that an interrupted campaign resumes exactly.

Schema (every key optional unless marked)::

    [campaign]
    name = "default"                  # default: the file's stem
    fmu_directory = "../../build/fmus"  # base of the FMU paths, relative to this file
    time_limit = 300.0                # s per scenario; a scenario running longer is killed
    trajectory_format = "csv"         # "csv" or "parquet"
    derivation = "mine.md"            # the document the audit reads, relative to this file
                                      # (default: validation/derivations/hand-derivation.md)

    [plants.inverted]                 # one table per plant, any name
    fmu = "fmi2/InvertedDoublePendulum.fmu"   # required, relative to fmu_directory
    configuration = "inverted"        # "inverted" or "gantry"; needed by the truth checks
    name_map = "names.toml"           # FMU with other variable names (validation.namemap);
                                      # relative to this file

    [controllers.lqr]
    fmu = "controllers/LqrController.fmu"     # required
    parameters = { r_F = 0.1 }        # start values of the controller FMU
    settles = true                    # closed_loop expects the state at the set-point at stop time

    [tolerances]                      # campaign-wide, overridden per group
    closed_loop = 1e-3                # |state - set-point| at stop time, SI units
    trajectory = 1e-6                 # tube: rel and abs_floor of validation.tubes (default:
                                      # validation.fmu_checks.TRAJECTORY_TOLERANCE)

    [[scenarios]]                     # a group
    name = "truth"                    # required, unique
    checks = ["trajectory", "energy"] # required, see CHECKS
    plants = ["inverted"]             # plant names; the group runs on each
    controllers = ["lqr"]             # controller names (closed_loop, step_size_study)
    stop_time = 3.0                   # s
    step_size = 0.01                  # s: communication step, output interval of truth checks
    order = "gauss-seidel"            # or "jacobi", or a list of both (closed loop)
    parameters = { m2 = [1.0, 2.0] }  # plant parameters (kg, m, m/s^2); lists multiply
    initial = { theta1 = [0.1, 0.3] } # initial state (m, rad, m/s, rad/s); lists multiply
    controller_parameters = { x_ref = 1.0 }   # controller start values (x_ref in m)
    inputs = { T1 = 0.2 }             # constant plant inputs (N, N m); lists multiply
    step_input = { time = 1.0, before = {}, after = { F = 1.5 } }   # truth checks only
    disturbances = [{ target = "plant.F", kind = "impulse", time = 0.5, magnitude = 0.2 }]
                                      # kind "step" (default; N) or "impulse" (N s)
    saturations = [{ target = "plant.F", lower = -20.0, upper = 20.0 }]
    noise = { seed = 0, standard_deviations = { "plant.theta1" = 1e-3 } }
    steps = [1e-3, 2e-3, 5e-3]        # step_size_study: communication steps, s
    tolerances = { closed_loop = 1e-3 }
    cases = [{ parameters = { m1 = 2.0 }, initial = { theta1 = 0.2 } }]  # explicit list
                                      # (or [[scenarios.cases]] tables); a case may be named

``controllers``, ``controller_parameters``, ``order``, ``disturbances``, ``saturations`` and
``noise`` belong to the co-simulation checks (closed_loop, step_size_study), ``step_input`` to
the truth checks; given to a group without such a check they are reported, not ignored.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Mapping

from cosim.config import CouplingOrder, Disturbance, DisturbanceKind, Saturation, SensorNoise
from cosim.controllers.native import native_design
from fmu.archive import FmuFileError, check_fmu
from fmu.files import sha256_of
from fmu.files import ProblemsError
from validation.conventions import CONFIGURATIONS, DEFAULT_DOCUMENT, STATE_NAMES, map_path_for

#: Checks of an FMU against the first-principles truth (run by validation.fmu_checks).
TRUTH_CHECKS = ("trajectory", "linearisation", "eigenvalues", "controllability", "energy", "symmetry")
#: Every check a campaign can ask for.
CHECKS = ("audit", *TRUTH_CHECKS, "closed_loop", "step_size_study")
#: Checks that co-simulate a plant with a controller (or the plant alone for closed_loop).
COSIM_CHECKS = ("closed_loop", "step_size_study")
#: Tolerances a campaign may set: check -> meaning.
TOLERANCES = {
    "trajectory": "tube half-height relative to each signal's range, and its floor (validation.tubes)",
    "closed_loop": "largest |state - set-point| at stop time, SI units",
}
TRAJECTORY_FORMATS = ("csv", "parquet")
DEFAULT_TIME_LIMIT = 300.0  # s
DEFAULT_STOP_TIME = 3.0  # s
DEFAULT_STEP_SIZE = 1e-2  # s
#: Default tolerance of closed_loop: every state within 1e-3 (SI units) of the set-point.
DEFAULT_SETTLING_TOLERANCE = 1e-3
ID_LENGTH = 16  # hex digits of the sha256 kept in a scenario id


class CampaignError(ProblemsError):
    """A campaign file cannot be used; :attr:`problems` lists every problem, each with its location."""

    def __init__(self, problems: list[str]):
        super().__init__("the campaign", problems)


@dataclass(frozen=True)
class FmuFile:
    """An FMU a scenario uses, identified by its content.

    Parameters
    ----------
    name : str
        The campaign's name for it (``"inverted"``, ``"lqr"``).
    path : Path
        Where the campaign found it (the runner may ship it elsewhere: see ``sha256``).
    sha256 : str
        Hash of the file; part of the scenario id, so a rebuilt FMU reruns its scenarios.
    """

    name: str
    path: Path
    sha256: str


@dataclass(frozen=True)
class DerivationFile:
    """The hand derivation an audit reads, identified with its map by their content.

    Parameters
    ----------
    path : Path
        The Markdown document (its map: :func:`validation.conventions.map_path_for`).
    sha256, map_sha256 : str
        Hashes of the document and of its map; part of the audit scenario's id, so that an edited
        document or map reruns the audit.
    """

    path: Path
    sha256: str
    map_sha256: str


@dataclass(frozen=True)
class CampaignScenario:
    """One expanded scenario: everything needed to run its checks.

    Values are in SI units (s, kg, m, rad, N, N m). Mappings are plain dicts sorted by key.

    Parameters
    ----------
    group : str
        Name of the group it came from.
    label : str
        Human-readable, unique in the campaign: ``"truth/inverted/theta1=0.1"``.
    checks : tuple[str, ...]
        Checks to run, in :data:`CHECKS` order.
    plant, controller : FmuFile or None
        The FMUs.
    configuration : str or None
        ``"inverted"`` or ``"gantry"`` when the plant is one of the suite's.
    name_map : str or None
        Path of the plant's name map file.
    parameters, initial_state, inputs, controller_parameters : dict
        Plant parameters, initial state, constant inputs, controller start values.
    step_input : dict or None
        ``{"time", "before", "after"}`` for the truth checks.
    disturbances, saturations : tuple[dict, ...]
        As :class:`cosim.config.Disturbance` and :class:`cosim.config.Saturation` fields.
    noise : dict or None
        ``{"seed", "standard_deviations"}`` as :class:`cosim.config.SensorNoise`.
    stop_time, step_size : float
        s.
    order : str
        Coupling order of the co-simulation.
    steps : tuple[float, ...]
        Communication steps of the step-size study, s.
    tolerances : dict
        Check name -> tolerance.
    settles : bool
        Whether closed_loop expects the controller to hold the plant at its set-point.
    derivation : DerivationFile or None
        The document the audit reads (audit scenarios only).
    """

    group: str
    label: str
    checks: tuple[str, ...]
    plant: FmuFile | None = None
    controller: FmuFile | None = None
    configuration: str | None = None
    name_map: str | None = None
    parameters: dict = field(default_factory=dict)
    initial_state: dict = field(default_factory=dict)
    inputs: dict = field(default_factory=dict)
    controller_parameters: dict = field(default_factory=dict)
    step_input: dict | None = None
    disturbances: tuple = ()
    saturations: tuple = ()
    noise: dict | None = None
    stop_time: float = DEFAULT_STOP_TIME
    step_size: float = DEFAULT_STEP_SIZE
    order: str = CouplingOrder.GAUSS_SEIDEL.value
    steps: tuple = ()
    tolerances: dict = field(default_factory=dict)
    settles: bool = True
    derivation: DerivationFile | None = None

    def definition(self) -> dict:
        """The canonical, JSON-serialisable definition: what the id is the hash of.

        FMUs enter by name and content hash, not by path, so moving the build folder keeps the
        ids while rebuilding an FMU changes them.
        """
        def fmu(file: FmuFile | None) -> dict | None:
            return None if file is None else {"name": file.name, "sha256": file.sha256}

        definition = {
            "group": self.group, "label": self.label, "checks": list(self.checks),
            "plant": fmu(self.plant), "controller": fmu(self.controller),
            "configuration": self.configuration, "name_map": self.name_map,
            "parameters": self.parameters, "initial_state": self.initial_state, "inputs": self.inputs,
            "controller_parameters": self.controller_parameters, "step_input": self.step_input,
            "disturbances": list(self.disturbances), "saturations": list(self.saturations),
            "noise": self.noise, "stop_time": self.stop_time, "step_size": self.step_size,
            "order": self.order, "steps": list(self.steps), "tolerances": self.tolerances,
            "settles": self.settles,
        }
        if self.derivation is not None:  # only audit scenarios: the others keep their ids
            definition["derivation"] = {"sha256": self.derivation.sha256, "map_sha256": self.derivation.map_sha256}
        return definition

    @property
    def id(self) -> str:
        """Stable id: the first :data:`ID_LENGTH` hex digits of the sha256 of :meth:`definition`."""
        canonical = json.dumps(self.definition(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()[:ID_LENGTH]

    @property
    def fmus(self) -> tuple[FmuFile, ...]:
        """The FMUs the scenario loads."""
        return tuple(f for f in (self.plant, self.controller) if f is not None)


@dataclass(frozen=True)
class Campaign:
    """A loaded, checked and expanded campaign file."""

    path: Path
    name: str
    time_limit: float  # s per scenario
    trajectory_format: str
    scenarios: tuple[CampaignScenario, ...]

    def fmus(self) -> dict[str, FmuFile]:
        """Every FMU of the campaign by content hash."""
        return {f.sha256: f for scenario in self.scenarios for f in scenario.fmus}


# -------------------------------------------------------------------------------------------
# checking: one pass over the whole file, collecting problems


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


def _check_names(names, known_names: set[str] | None, where: str, what: str, problems: _Problems) -> None:
    """Report names an FMU does not have (``known_names`` None: the FMU could not be read)."""
    if known_names is None:
        return
    for name in names:
        if name not in known_names:
            problems.add(_join(where, name), f"the {what} FMU has no variable {name!r}")


@dataclass
class _FmuEntry:
    """A plant or controller table, checked."""

    file: FmuFile | None  # None when the file is missing or unusable
    variables: set[str] | None  # None when unknown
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
    entry.variables = {v.name for v in description.modelVariables}
    design = native_design(path)
    if design is not None:  # the runner designs its gains from these, as dipc simulate --set does
        entry.variables |= {parameter for parameter, _ in design.defaults}
    return entry


# -------------------------------------------------------------------------------------------
# loading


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


def load_campaign(path: Path | str) -> Campaign:
    """Read, check and expand a campaign file.

    Parameters
    ----------
    path : path
        The TOML file; relative paths inside it are relative to its folder (FMU paths to
        ``[campaign] fmu_directory``).

    Returns
    -------
    Campaign
        With its scenarios in file order, each group expanded in a fixed order.

    Raises
    ------
    CampaignError
        Listing every problem: TOML syntax, unknown keys, wrong types, missing or unusable
        FMU files, unknown plant, controller or variable names, checks without what they need.
    """
    path = Path(path).resolve()
    problems = _Problems(path.name)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as error:
        raise CampaignError([f"{path}: cannot read the file: {error.strerror}"]) from None
    except tomllib.TOMLDecodeError as error:
        raise CampaignError([f"{path.name}: not valid TOML: {error}"]) from None

    data = _table(data, "", TOP_LEVEL_KEYS, problems)
    settings = _table(data.get("campaign", {}), "campaign", CAMPAIGN_KEYS, problems)
    name = _string(settings.get("name", path.stem), "campaign.name", problems) or path.stem
    base = path.parent
    if "fmu_directory" in settings:
        directory = _string(settings["fmu_directory"], "campaign.fmu_directory", problems)
        base = (path.parent / directory).resolve() if directory is not None else base
        if directory is not None and not base.is_dir():
            problems.add("campaign.fmu_directory", f"folder not found: {base}")
    time_limit = _number(settings.get("time_limit", DEFAULT_TIME_LIMIT), "campaign.time_limit", problems,
                         positive=True) or DEFAULT_TIME_LIMIT
    trajectory_format = _string(settings.get("trajectory_format", "csv"), "campaign.trajectory_format",
                                problems, TRAJECTORY_FORMATS) or "csv"
    derivation = _derivation(settings, path.parent, problems)

    plants = _fmu_tables(data.get("plants", {}), "plants", base, PLANT_KEYS, problems, path.parent)
    controllers = _fmu_tables(data.get("controllers", {}), "controllers", base, CONTROLLER_KEYS, problems,
                              path.parent)
    tolerances = _tolerances(data.get("tolerances", {}), "tolerances", problems)

    groups = data.get("scenarios", [])
    if not isinstance(groups, list) or not all(isinstance(g, dict) for g in groups):
        problems.add("scenarios", f"expected an array of tables ([[scenarios]]), got {_describe(groups)}")
        groups = []
    if not groups:
        problems.add("scenarios", "the campaign has no scenarios")
    scenarios: list[CampaignScenario] = []
    seen_groups: set[str] = set()
    for index, group in enumerate(groups):
        scenarios += _expand_group(group, f"scenarios[{index}]", plants, controllers, tolerances, seen_groups,
                                   problems)
    if problems.items:
        raise CampaignError(problems.items)
    scenarios = [replace(s, derivation=derivation) if "audit" in s.checks else s for s in scenarios]
    labels = [s.label for s in scenarios]
    duplicates = sorted({label for label in labels if labels.count(label) > 1})
    if duplicates:
        raise CampaignError([f"{path.name}: scenarios: the same scenario is listed twice: {label}"
                             for label in duplicates])
    return Campaign(path, name, time_limit, trajectory_format, tuple(scenarios))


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


def _expand_group(group: dict, where: str, plants: dict[str, _FmuEntry], controllers: dict[str, _FmuEntry],
                  campaign_tolerances: dict[str, float], seen_groups: set[str],
                  problems: _Problems) -> list[CampaignScenario]:
    """Check one ``[[scenarios]]`` group and expand it; [] when it has problems."""
    count_before = len(problems.items)
    group = _table(group, where, GROUP_KEYS, problems, required=("name", "checks"))
    name = _string(group["name"], _join(where, "name"), problems) if "name" in group else None
    if name is not None:
        if name in seen_groups:
            problems.add(_join(where, "name"), f"group name {name!r} is used twice")
        seen_groups.add(name)
    checks = _string_list(group.get("checks", []), _join(where, "checks"), problems, CHECKS)
    if "checks" in group and not checks and not group["checks"]:
        problems.add(_join(where, "checks"), "expected at least one check")
    plant_names = _string_list(group.get("plants", []), _join(where, "plants"), problems)
    controller_names = _string_list(group.get("controllers", []), _join(where, "controllers"), problems)
    for index, plant in enumerate(plant_names):
        if plant not in plants:
            problems.add(_join(_join(where, "plants"), index), f"no plant {plant!r} (plants: {', '.join(plants)})")
    for index, controller in enumerate(controller_names):
        if controller not in controllers:
            problems.add(_join(_join(where, "controllers"), index),
                         f"no controller {controller!r} (controllers: {', '.join(controllers)})")
    _require_context(checks, plant_names, controller_names, plants, where, problems)

    stop_time = _number(group.get("stop_time", DEFAULT_STOP_TIME), _join(where, "stop_time"), problems, True)
    step_size = _number(group.get("step_size", DEFAULT_STEP_SIZE), _join(where, "step_size"), problems, True)
    if stop_time is not None and step_size is not None and step_size > stop_time:
        problems.add(_join(where, "step_size"), f"{step_size} s is longer than stop_time {stop_time} s")
    orders = _string_list(group.get("order", CouplingOrder.GAUSS_SEIDEL.value), _join(where, "order"), problems,
                          tuple(o.value for o in CouplingOrder))
    axes = {key: _value_axes(group[key], _join(where, key), problems) for key in AXIS_KEYS if key in group}
    steps = _steps(group, checks, where, problems)
    cases = _cases(group.get("cases", [{}]), _join(where, "cases"), problems)
    modifiers = _modifiers(group, where, problems)
    _require_applicable(group, checks, where, problems)
    for plant in plant_names:
        if plant in plants:
            for key in ("parameters", "initial", "inputs"):
                _check_names(axes.get(key, {}), _plant_variables(plants[plant]), _join(where, key),
                             f"plant {plant!r}", problems)
    for controller in controller_names:
        if controller in controllers:
            _check_names(axes.get("controller_parameters", {}), controllers[controller].variables,
                         _join(where, "controller_parameters"), f"controller {controller!r}", problems)
    tolerances = {**campaign_tolerances, **_tolerances(group.get("tolerances", {}), _join(where, "tolerances"),
                                                       problems)}
    unusable = [n for n in plant_names if n in plants and plants[n].file is None]
    unusable += [n for n in controller_names if n in controllers and controllers[n].file is None]
    if len(problems.items) > count_before or unusable:
        return []  # the problems are reported; an unusable FMU was reported with its table

    scenarios = _scenarios_of_group(
        name, tuple(c for c in CHECKS if c in checks), [plants[p] for p in plant_names] or [None],
        [controllers[c] for c in controller_names] or [None], orders, axes, cases,
        dict(stop_time=stop_time, step_size=step_size, steps=steps, tolerances=tolerances, **modifiers))
    return _checked_by_their_stages(scenarios, where, problems)


def _scenarios_of_group(name: str, checks: tuple[str, ...], plant_choices: list, controller_choices: list,
                        order_choices: list[str], axes: dict, cases: list[dict],
                        common: dict) -> list[CampaignScenario]:
    """The cross product plants x controllers x orders x cases x list-valued entries of a checked group."""
    scenarios = []
    for plant, controller, order, case in itertools.product(plant_choices, controller_choices, order_choices,
                                                             cases):
        for values in _combinations(axes, case):
            parts = [name]
            parts += [p.file.name for p in (plant, controller) if p is not None]
            if len(order_choices) > 1:
                parts.append(order)
            parts += [case["name"]] if "name" in case else []
            varying = [f"{k}={v:g}" for table in values.values() for k, v in table.items()
                       if _varies(k, axes, case)]
            parts += [",".join(varying)] if varying else []
            controller_settings = controller.settings if controller else {}
            scenarios.append(CampaignScenario(
                group=name, label="/".join(parts), checks=checks,
                plant=plant.file if plant else None, controller=controller.file if controller else None,
                configuration=plant.settings.get("configuration") if plant else None,
                name_map=plant.settings.get("name_map") if plant else None,
                parameters=values["parameters"], initial_state=values["initial_state"], inputs=values["inputs"],
                controller_parameters={**controller_settings.get("parameters", {}),
                                       **values["controller_parameters"]},
                order=order, settles=controller_settings.get("settles", True), **common))
    return scenarios


def _checked_by_their_stages(scenarios: list[CampaignScenario], where: str,
                             problems: _Problems) -> list[CampaignScenario]:
    """Build each scenario's truth scenario and signal modifiers, so that the checks of
    :mod:`validation.scenarios` and :mod:`cosim.config` (grid multiples, step times, signal
    names, limits) are reported at load time; each distinct problem once per group."""
    found: list[str] = []
    for scenario in scenarios:
        try:
            if any(c in TRUTH_CHECKS for c in scenario.checks):
                truth_scenario(scenario)
            signal_modifiers(scenario)
        except ValueError as error:  # validation's ValueError and cosim's CosimConfigError
            message = str(error).replace(f"scenario {scenario.label!r}: ", "")
            if message not in found:
                found.append(message)
    for message in found:
        problems.add(where, message)
    return [] if found else scenarios


def truth_scenario(scenario: CampaignScenario):
    """The :class:`validation.scenarios.Scenario` of the truth checks of ``scenario``.

    Raises
    ------
    ValueError
        Listing what the truth cannot simulate (unknown names, grid, step time).
    """
    from validation.scenarios import Scenario, StepInput

    step = scenario.step_input
    inputs = StepInput(step["before"], step["after"], step["time"]) if step else scenario.inputs
    return Scenario(scenario.label, scenario.configuration, parameters=scenario.parameters,
                    initial_state=scenario.initial_state, inputs=inputs, stop_time=scenario.stop_time,
                    output_interval=scenario.step_size)


def signal_modifiers(scenario: CampaignScenario) -> dict:
    """``disturbances``, ``saturations`` and ``noise`` of ``scenario`` as the
    :class:`cosim.config.Scenario` fields.

    Raises
    ------
    cosim.errors.CosimConfigError
        For a malformed signal name, an unknown kind, lower limit above upper, negative noise.
    """
    noise = scenario.noise
    return {"disturbances": tuple(Disturbance(**d) for d in scenario.disturbances),
            "saturations": tuple(Saturation(**s) for s in scenario.saturations),
            "noise": SensorNoise(noise["standard_deviations"], noise["seed"]) if noise else None}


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


def _plant_variables(entry: _FmuEntry) -> set[str] | None:
    """The names a plant accepts: its FMU variables, or the suite's names through a name map."""
    if entry.variables is None or "name_map" in entry.settings:
        return None  # a name map translates the suite's names; fmu_checks reports what is missing
    return entry.variables


def _varies(key: str, axes: dict, case: dict) -> bool:
    """True when ``key`` takes several values in the group or is set by a case (so it names the scenario)."""
    in_axes = any(len(axis.get(key, ())) > 1 for axis in axes.values())
    in_unnamed_case = "name" not in case and any(key in case.get(group_key, {}) for group_key in AXIS_KEYS)
    return in_axes or in_unnamed_case


def _combinations(axes: dict[str, dict[str, list[float]]], case: dict) -> list[dict[str, dict[str, float]]]:
    """Cross product of every list-valued entry, with ``case`` overriding the group's values."""
    merged = {key: {**axes.get(key, {}), **{k: [v] for k, v in case.get(key, {}).items()}} for key in AXIS_KEYS}
    flat = [(key, name, values) for key, table in merged.items() for name, values in sorted(table.items())]
    combinations = []
    for choice in itertools.product(*(values for _, _, values in flat)):
        values = {field_name: {} for field_name in AXIS_KEYS.values()}
        for (key, name, _), value in zip(flat, choice):
            values[AXIS_KEYS[key]][name] = value
        combinations.append(values)
    return combinations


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
