"""Loading a campaign file: checked (:mod:`validation.campaign.schema`), then every group
expanded into its scenarios (cross product of list values, times its cases), each with a stable id.
"""
from __future__ import annotations

import itertools
import tomllib
from collections import Counter
from dataclasses import replace
from pathlib import Path

from cosim.config import CouplingOrder
from validation.campaign.definition import (CHECKS, Campaign, CampaignError, CampaignScenario, DEFAULT_STEP_SIZE,
                                            DEFAULT_STOP_TIME, DEFAULT_TIME_LIMIT, TRAJECTORY_FORMATS,
                                            TRUTH_CHECKS, signal_modifiers, truth_scenario)
from validation.campaign.schema import (AXIS_KEYS, CAMPAIGN_KEYS, CONTROLLER_KEYS, GROUP_KEYS, PLANT_KEYS,
                                        TOP_LEVEL_KEYS, _FmuEntry, _Problems, _cases, _check_names, _derivation,
                                        _describe, _fmu_tables, _join, _modifiers, _number, _plant_variables,
                                        _require_applicable, _require_context, _steps, _string, _string_list,
                                        _table, _tolerances, _value_axes)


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
    trajectory_format = _string(settings.get("trajectory_format", TRAJECTORY_FORMATS[0]),
                                "campaign.trajectory_format", problems, TRAJECTORY_FORMATS) or TRAJECTORY_FORMATS[0]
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
    label_counts = Counter(s.label for s in scenarios)
    duplicates = sorted(label for label, count in label_counts.items() if count > 1)
    if duplicates:
        raise CampaignError([f"{path.name}: scenarios: the same scenario is listed twice: {label}"
                             for label in duplicates])
    return Campaign(path, name, time_limit, trajectory_format, tuple(scenarios))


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
    # The group's values, then each case's: names and ranges against each FMU the group runs on.
    value_tables = [(_join(where, key), key, table) for key, table in axes.items()]
    value_tables += [(_join(_join(_join(where, "cases"), index), key), key, {k: [v] for k, v in case[key].items()})
                     for index, case in enumerate(cases) for key in AXIS_KEYS if key in case]
    for table_where, key, table in value_tables:
        if key == "controller_parameters":
            for controller in (c for c in controller_names if c in controllers):
                _check_names(table, controllers[controller].variables, table_where, f"controller {controller!r}",
                             problems)
        else:
            for plant in (p for p in plant_names if p in plants):
                _check_names(table, _plant_variables(plants[plant]), table_where, f"plant {plant!r}", problems)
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
        # The same for every combination of the case: the label's first parts, the names in it.
        parts = [name]
        parts += [p.file.name for p in (plant, controller) if p is not None]
        if len(order_choices) > 1:
            parts.append(order)
        parts += [case["name"]] if "name" in case else []
        named = {k for key in AXIS_KEYS for k in (*axes.get(key, {}), *case.get(key, {})) if _varies(k, axes, case)}
        controller_settings = controller.settings if controller else {}
        for values in _combinations(axes, case):
            varying = [f"{k}={v:g}" for table in values.values() for k, v in table.items() if k in named]
            scenarios.append(CampaignScenario(
                group=name, label="/".join(parts + [",".join(varying)] if varying else parts), checks=checks,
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
