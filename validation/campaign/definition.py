"""The campaign's definitions: what a campaign file describes, and the scenarios it expands into.

A campaign names the FMUs (plants and controllers), then lists *groups* of scenarios. Each
group says which checks to run and on which plants and controllers; its parameter values,
initial states, controller parameters and inputs may be single numbers or lists, and every list
multiplies the group (cross product). ``cases`` lists explicit combinations instead. Loading
(:mod:`validation.campaign.expansion`) checks the whole file and raises one :class:`CampaignError` listing every problem with its
location; expansion gives each scenario a stable id, the hash of its canonical definition
(FMUs by content, not by path), so that an interrupted campaign resumes exactly.

Schema (every key optional unless marked)::

    [campaign]
    name = "default"                  # default: the file's stem
    fmu_directory = "../../build/fmus"  # base of the FMU paths, relative to this file
    time_limit = 300.0                # s per scenario; a scenario running longer is killed
    trajectory_format = "parquet"     # "parquet" (default) or "csv" (closed-loop runs)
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
import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

from cosim.config import CouplingOrder, Disturbance, Saturation, SensorNoise
from fmu.files import ProblemsError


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


#: Formats of the stored closed-loop runs, the default first: Parquet is a quarter of CSV's size
#: (3 MB per 10 s run at 1 ms in CSV) and a sixth of its writing time; CSV is on request.
TRAJECTORY_FORMATS = ("parquet", "csv")
DEFAULT_TIME_LIMIT = 300.0  # s
DEFAULT_STOP_TIME = 3.0  # s
DEFAULT_STEP_SIZE = 1e-2  # s


#: Default tolerance of closed_loop: every state within 1e-3 (SI units) of the set-point.
DEFAULT_SETTLING_TOLERANCE = 1e-3


ID_LENGTH = 16  # hex digits of the sha256 kept in a scenario id
#: The canonical JSON of a scenario's definition, which its id hashes: one encoder for all.
_CANONICAL_JSON = json.JSONEncoder(sort_keys=True, separators=(",", ":"))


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

    @cached_property
    def id(self) -> str:
        """Stable id: the first :data:`ID_LENGTH` hex digits of the sha256 of :meth:`definition`.

        Computed once per scenario (the runner asks for it at every step of storing and
        resuming; hashing 10,000 definitions takes a tenth of a second)."""
        canonical = _CANONICAL_JSON.encode(self.definition())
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
