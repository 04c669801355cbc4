"""A user's own scenarios for ``dipc equiv`` and ``dipc reference``, in the campaign syntax.

The file holds ``[[scenarios]]`` groups as a campaign file does (docs/campaign-file.md):
``name``, ``stop_time``, ``step_size``, ``parameters``, ``initial``, ``inputs`` (constant),
``step_input`` (``{ time, before, after }``) and ``cases``; every list multiplies the group.
Names are the model's own. The groups take no ``checks``, ``plants`` or co-simulation keys:
what runs is the comparison.

The campaign parser (:func:`validation.campaign.load_campaign`) reads and expands the groups:
each is handed to it as a group of the audit (the one check that runs on no plant, so no DIPC
name is assumed), ``step_input`` set aside and checked here, since the parser accepts it for the
truth checks only.
"""
from __future__ import annotations

import tempfile
import tomllib
from pathlib import Path

from .model_equivalence import InputSignal, ModelEquivalenceError, ModelScenario

#: Keys of a campaign group that make no sense in a comparison's scenario file.
REFUSED_KEYS = ("checks", "plants", "controllers", "order", "controller_parameters", "disturbances",
                "saturations", "noise", "steps", "tolerances")


def _toml(value) -> str:
    """``value`` (number, string, bool, list, table) as a TOML value."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(item) for item in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_toml(str(key))} = {_toml(item)}" for key, item in value.items()) + " }"
    raise ModelEquivalenceError(f"unsupported value {value!r}")


def _step(value, where: str) -> dict:
    if not isinstance(value, dict) or set(value) - {"time", "before", "after"} or "time" not in value:
        raise ModelEquivalenceError(f"{where}: expected {{ time = <s>, before = {{...}}, after = {{...}} }}")
    tables = [value.get("before", {}), value.get("after", {})]
    if not isinstance(value["time"], (int, float)) or not all(
            isinstance(t, dict) and all(isinstance(v, (int, float)) for v in t.values()) for t in tables):
        raise ModelEquivalenceError(f"{where}: time must be a number, before and after tables of numbers")
    return {"time": float(value["time"]), "before": dict(tables[0]), "after": dict(tables[1])}


def load_scenario_file(path: str | Path) -> tuple[ModelScenario, ...]:
    """The expanded scenarios of a scenario file, in file order.

    Raises
    ------
    ModelEquivalenceError
        Listing what is wrong: TOML syntax, refused or unknown keys, wrong types, a step time
        off the grid (each problem as the campaign parser states it).
    """
    from .campaign import CampaignError, load_campaign

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as error:
        raise ModelEquivalenceError(f"{path}: cannot read the scenario file: {error.strerror}") from None
    except tomllib.TOMLDecodeError as error:
        raise ModelEquivalenceError(f"{path}: not valid TOML: {error}") from None
    groups = data.get("scenarios")
    if set(data) != {"scenarios"} or not isinstance(groups, list) or not groups:
        raise ModelEquivalenceError(f"{path}: expected [[scenarios]] groups only, got {sorted(data) or 'nothing'}")
    steps, lines = {}, []
    for index, group in enumerate(groups):
        refused = sorted(set(group) & set(REFUSED_KEYS))
        if refused:
            raise ModelEquivalenceError(f"{path}: scenarios[{index}]: {', '.join(refused)} do not apply to a "
                                        "comparison's scenarios")
        group = dict(group)
        if "step_input" in group:
            steps[group.get("name")] = _step(group.pop("step_input"), f"{path}: scenarios[{index}].step_input")
        lines += ["[[scenarios]]", 'checks = ["audit"]', *(f"{key} = {_toml(value)}" for key, value in group.items()),
                  ""]
    with tempfile.TemporaryDirectory(prefix="dipc-scenarios-") as folder:
        wrapped = Path(folder) / path.name
        wrapped.write_text("\n".join(lines))
        try:
            campaign = load_campaign(wrapped)
        except CampaignError as error:
            raise ModelEquivalenceError(f"{path}: " + "; ".join(error.problems)) from None
    scenarios = []
    for scenario in campaign.scenarios:
        step = steps.get(scenario.group)
        inputs = {name: InputSignal("constant", float(value), 0.0) for name, value in scenario.inputs.items()}
        if step is not None:
            for name in step["before"].keys() | step["after"].keys():
                before = float(step["before"].get(name, scenario.inputs.get(name, 0.0)))
                inputs[name] = InputSignal("step", before, float(step["after"].get(name, before)) - before,
                                           step["time"])
        model_scenario = ModelScenario(scenario.label, 0.0, scenario.stop_time, scenario.step_size,
                                       start_values={**scenario.parameters, **scenario.initial_state}, inputs=inputs)
        if step is not None and not 0 < step["time"] < scenario.stop_time:
            raise ModelEquivalenceError(f"{path}: {scenario.label}: step time {step['time']} s must lie inside "
                                        f"(0, {scenario.stop_time}) s")
        scenarios.append(model_scenario)
    return tuple(scenarios)
