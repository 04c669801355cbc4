"""Checks of a configured co-simulation before it runs, for ``dipc simulate``.

Each returns messages rather than raising, so the command lists every problem at once: start
values the FMU cannot take (:func:`start_value_problems`, from the model descriptions alone,
before anything is loaded), components left unconnected (:func:`unconnected_components`), a
controller whose outputs drive nothing (:func:`undriving_controller`), and controllers designed
for another plant (:func:`design_warnings`).
"""
from __future__ import annotations

import difflib
import json
import math
import zipfile
from pathlib import Path

from fmu.archive import check_fmu

from .config import SystemConfig, split_signal
from .errors import UnknownVariableError
from .master import CoSimulation

#: Resource of the suite's state-feedback controller FMUs naming the plant their gain is designed on.
DESIGN_RESOURCE = "resources/linearisation.json"


def _bound(variable, name: str) -> float | None:
    """The variable's min or max (its declared type's when it has none), or None."""
    for source in (variable, getattr(variable, "declaredType", None)):
        value = getattr(source, name, None) if source is not None else None
        if value not in (None, ""):
            return float(value)
    return None


def unit_of(variable) -> str:
    """The variable's unit (its declared type's when it has none), or ``""``."""
    for source in (variable, getattr(variable, "declaredType", None)):
        unit = getattr(source, "unit", None) if source is not None else None
        if unit:
            return str(unit)
    return ""


def settable_problem(variable, value: float) -> str | None:
    """Why ``variable`` cannot be given ``value`` before initialisation, or None.

    Following the FMI rules for what may be set in Instantiated mode: parameters and inputs, and
    variables with an exact or approximate start value (states); not constants, calculated
    parameters (final, computed from others), computed outputs and locals, or a value outside
    the declared ``[min, max]``.
    """
    kind = f"{variable.causality} ({variable.variability}" + (f", initial {variable.initial})" if variable.initial
                                                               else ")")
    if variable.variability == "constant":
        return f"is a constant, {kind}; it cannot be set"
    if variable.causality == "calculatedParameter":
        return f"is a calculated (final) parameter, {kind}: the FMU computes it from other parameters"
    if variable.causality == "independent":
        return "is the independent variable (time)"
    if variable.causality in ("output", "local") and variable.initial in (None, "calculated"):
        return f"is {'an output' if variable.causality == 'output' else 'a local variable'} the FMU computes, {kind}"
    lower, upper = _bound(variable, "min"), _bound(variable, "max")
    if (lower is not None and value < lower) or (upper is not None and value > upper) or math.isnan(value):
        unit = unit_of(variable)
        interval = f"[{'-inf' if lower is None else f'{lower:g}'}, {'inf' if upper is None else f'{upper:g}'}]"
        return f"= {value:g} is outside its range {interval}{' ' + unit if unit else ''} ({variable.causality})"
    return None


def start_value_problems(system: SystemConfig) -> list[str]:
    """Every start value of ``system`` its FMU cannot take (a name it lacks, a variable that
    cannot be set, a value outside its range), one message each.

    Read from the model descriptions only, so it runs before anything is loaded: a native
    controller's gain design runs the plant at its start values, which must be checked first.

    Raises
    ------
    FileNotFoundError, fmu.archive.FmuFileError
        A component's file is missing or no usable FMU.
    """
    from .controllers.native import native_design

    problems = []
    for component in system.components:
        variables = {variable.name: variable for variable in check_fmu(component.path).modelVariables}
        names_of_aliases = {alias: name for name, alias in component.aliases.items()}
        design = native_design(component.path)
        design_parameters = {name for name, _ in design.defaults} if design is not None else set()
        for name, value in component.start_values.items():
            if name in design_parameters:  # a weight or pole the gain design takes, not the FMU
                continue
            variable = variables.get(names_of_aliases.get(name, name))
            if variable is None:
                known = [*variables, *component.aliases.values()]
                problems.append(str(UnknownVariableError(component.path, name, component.name, known)))
                continue
            problem = settable_problem(variable, float(value))
            if problem:
                problems.append(f"{component.name}.{name} {problem}")
    return problems


def unconnected_components(cosimulation: CoSimulation) -> list[str]:
    """Components of a system of several whose inputs are all left unconnected (their names
    match no output), one message each with the closest output names of the others."""
    components = cosimulation.system.components
    if len(components) < 2:
        return []
    connected = {split_signal(c.target)[0] for c in cosimulation.connections}
    problems = []
    for component in components:
        instance = cosimulation.instances[component.name]
        inputs = instance.names_with_causality("input")
        if not inputs or component.name in connected:
            continue
        outputs = [f"{other.name}.{name}" for other in components if other is not component
                   for name in cosimulation.instances[other.name].names_with_causality("output")]
        hints = []
        for name in inputs:
            hints.append(f"{name} (closest outputs: {', '.join(close)})" if (close := closest_names(name, outputs))
                         else f"{name} (no output resembles it)")
        problems.append(f"no input of {component.name} ({instance.path.name}) is connected: {'; '.join(hints)}; "
                        "rename them with a name map (--map) or connect them (--connect SOURCE=TARGET)")
    return problems


def undriving_controller(cosimulation: CoSimulation, controller: str) -> list[str]:
    """The component ``controller`` when none of its real outputs drives anything (its force goes
    to no input of the plant), as one message naming those outputs and the inputs nothing drives:
    the loop would run, open, and look fine. A controller only: a plant's outputs may well be
    left unread (an open-loop source driving it reads none)."""
    components = cosimulation.system.components
    if controller not in cosimulation.instances or len(components) < 2:
        return []
    outputs = cosimulation.instances[controller].names_with_causality("output")
    if not outputs or any(split_signal(c.source)[0] == controller for c in cosimulation.connections):
        return []
    driven = {c.target for c in cosimulation.connections}
    undriven = [f"{each.name}.{name}" for each in components
                for name in cosimulation.instances[each.name].names_with_causality("input")
                if f"{each.name}.{name}" not in driven]
    return [f"no output of {controller} ({cosimulation.instances[controller].path.name}) drives anything: "
            f"{', '.join(f'{controller}.{name}' for name in outputs)}; inputs nothing drives: "
            f"{', '.join(undriven) or 'none'}; rename them with a name map (--map) or connect them "
            "(--connect SOURCE=TARGET)"]


def closest_names(name: str, signals: list[str], count: int = 3) -> list[str]:
    """The signals whose variable name is closest to ``name``: similar spellings (difflib), and
    names that begin like it ("F" and "force"), ignoring case."""
    variables = {split_signal(s)[1].lower(): s for s in signals}
    similar = difflib.get_close_matches(name.lower(), list(variables), n=count, cutoff=0.5)
    similar += [v for v in variables if v not in similar and (v.startswith(name.lower()) or name.lower().startswith(v))]
    return [variables[v] for v in similar[:count]]


def design_warnings(cosimulation: CoSimulation) -> list[str]:
    """Controllers whose gain was designed for another plant model, or other plant parameters,
    than the plant they are connected to."""
    warnings = []
    feeds = {}
    for connection in cosimulation.connections:
        feeds.setdefault(split_signal(connection.source)[0], set()).add(split_signal(connection.target)[0])
    for component in cosimulation.system.components:
        design = _design(component.path)
        if design is None:
            continue
        for plant_name in sorted(feeds.get(component.name, ())):
            plant = cosimulation.instances[plant_name]
            designed_for = Path(design.get("plant", "")).stem
            model = plant.model_description.modelName
            if designed_for and designed_for != model.split(".")[-1]:  # "DIPC.GantryDoublePendulum"
                warnings.append(f"{component.name}'s gain was designed for the plant model {designed_for}, but it "
                                f"controls {model} ({plant.path.name}); expect a poor or unstable loop")
            designed_at = design.get("parameters") or {}
            changed = [f"{name} = {plant.start_value(name):g} (designed at {designed_at.get(name, default):g})"
                       for name, default in _parameter_defaults(plant).items()
                       if not math.isclose(plant.start_value(name), designed_at.get(name, default))]
            if changed:
                warnings.append(f"{component.name}'s gain was designed for other plant parameters: "
                                f"{', '.join(changed)}")
    return warnings


def _parameter_defaults(instance) -> dict[str, float]:
    """The FMU's real parameters and their start values from the model description."""
    return {name: float(variable.start) for name, variable in instance.variables.items()
            if variable.causality == "parameter" and variable.type in ("Real", "Float64")
            and variable.start not in (None, "")}


def _design(path: Path) -> dict | None:
    """The plant a suite controller FMU was designed on (its packed linearisation), or None."""
    try:
        with zipfile.ZipFile(path) as archive:
            return json.loads(archive.read(DESIGN_RESOURCE))
    except (KeyError, OSError, ValueError, zipfile.BadZipFile):  # not a suite controller
        return None
