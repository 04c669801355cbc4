"""The campaign-file reference (docs/campaign-file.md), generated from the campaign parser.

Which keys each table accepts is asked of :func:`validation.campaign.load_campaign` itself: a
probe file puts an unknown key into the table and the parser's own problem message lists the
keys it knows. Defaults come from the parser's constants. Only the meaning, type and unit of
each key are written here (:data:`KEYS`); a test checks that they cover exactly the keys the
parser accepts and that the committed file is the generated one, so the reference cannot drift.

``python -m validation.campaign_reference`` rewrites docs/campaign-file.md.
"""
from __future__ import annotations

import re
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from cosim.config import CouplingOrder, DisturbanceKind

from . import campaign

REFERENCE_FILE = Path(__file__).resolve().parents[1] / "docs" / "campaign-file.md"
PROBE_KEY = "zz_probe_key"


@dataclass(frozen=True)
class Key:
    """One key of a table: its TOML type, unit, default and meaning."""

    type: str
    unit: str
    default: str
    meaning: str


def _names(values) -> str:
    return ", ".join(f'"{v}"' for v in values)


#: Table -> (TOML that puts PROBE_KEY into it, its keys). The probe is completed by
#: :func:`accepted_keys` into a file the parser reads as far as the unknown key.
TABLES: dict[str, tuple[str, dict[str, Key]]] = {
    "top level": (f"{PROBE_KEY} = 1\n", {
        "campaign": Key("table", "", "all defaults", "settings of the whole campaign (below)"),
        "plants": Key("table of tables", "", "none", "the plant FMUs, one table each under any name: [plants.NAME]"),
        "controllers": Key("table of tables", "", "none",
                           "the controller FMUs, one table each under any name: [controllers.NAME]"),
        "tolerances": Key("table", "", "the checks' defaults", "campaign-wide tolerances, overridden per group"),
        "scenarios": Key("array of tables", "", "required", "the groups of scenarios: [[scenarios]]"),
    }),
    "[campaign]": (f"[campaign]\n{PROBE_KEY} = 1\n", {
        "name": Key("string", "", "the file's stem", "the campaign's name in the results and the report"),
        "fmu_directory": Key("string (path)", "", "the file's folder",
                             "base of the FMU paths, relative to the campaign file (e.g. \"../../build/fmus\")"),
        "time_limit": Key("number > 0", "s", f"{campaign.DEFAULT_TIME_LIMIT:g}",
                          "wall time a scenario may run; a scenario running longer is killed and recorded as an error"),
        "trajectory_format": Key("string", "", f'"{campaign.TRAJECTORY_FORMATS[0]}"',
                                 f"format of the stored trajectories: {_names(campaign.TRAJECTORY_FORMATS)}; CSV "
                                 "is readable anywhere, Parquet a quarter of the size and a sixth of the writing time "
                                 "(for campaigns of many long runs)"),
        "derivation": Key("string (path)", "", f"`{campaign.DEFAULT_DOCUMENT.relative_to(REFERENCE_FILE.parents[1])}`",
                          "the hand derivation the audit checks (Markdown), relative to the campaign file; its map "
                          "is the FILE.toml beside it, else the suite's; an edited document or map reruns the audit"),
    }),
    "[plants.NAME]": (f'[plants.probe]\nfmu = "absent.fmu"\n{PROBE_KEY} = 1\n', {
        "fmu": Key("string (path)", "", "required", "the plant FMU, relative to fmu_directory"),
        "configuration": Key("string", "", "none",
                             f"{_names(campaign.CONFIGURATIONS)}: which truth the truth checks compare with "
                             "(required by them)"),
        "name_map": Key("string (path)", "", "none",
                        "TOML name map for an FMU whose variable names differ from the suite's "
                        "(cosim/README.md), relative to the campaign file"),
    }),
    "[controllers.NAME]": (f'[controllers.probe]\nfmu = "absent.fmu"\n{PROBE_KEY} = 1\n', {
        "fmu": Key("string (path)", "", "required", "the controller FMU, relative to fmu_directory"),
        "parameters": Key("table of numbers", "the FMU's", "the FMU's start values",
                          "start values of the controller FMU's parameters, e.g. { r_F = 0.1 }; for a native "
                          "controller (modelica/DIPC/Controllers) also its design weights q_<state>, r_F "
                          "(1/N²) or poles pole1 ... pole6 (1/s), from which its gains are designed, as with "
                          "`dipc simulate --set controller.q_x=...`"),
        "settles": Key("boolean", "", "true",
                       "whether closed_loop expects every state at its set-point at stop time"),
    }),
    "[tolerances] and a group's tolerances": (f"[tolerances]\n{PROBE_KEY} = 1\n", {
        "trajectory": Key("number > 0", "1 (relative)", "validation.fmu_checks' TRAJECTORY_TOLERANCE",
                          "tube of the trajectory check: half-height relative to each signal's range, and its "
                          "floor (validation/tubes.py)"),
        "closed_loop": Key("number > 0", "SI units of each state", f"{campaign.DEFAULT_SETTLING_TOLERANCE:g}",
                           "largest |state - set-point| at stop time for closed_loop"),
    }),
    "[[scenarios]] (a group)": (f'[[scenarios]]\nname = "probe"\nchecks = ["audit"]\n{PROBE_KEY} = 1\n', {
        "name": Key("string", "", "required", "the group's name, unique; part of every scenario's label"),
        "checks": Key("array of strings", "", "required", f"checks to run, at least one of {_names(campaign.CHECKS)}"),
        "plants": Key("array of strings", "", "[]", "names of [plants.NAME] tables; the group runs on each"),
        "controllers": Key("array of strings", "", "[]",
                           "names of [controllers.NAME] tables (closed_loop, step_size_study)"),
        "stop_time": Key("number > 0", "s", f"{campaign.DEFAULT_STOP_TIME:g}", "simulated time of each scenario"),
        "step_size": Key("number > 0", "s", f"{campaign.DEFAULT_STEP_SIZE:g}",
                         "communication step, and output interval of the truth checks"),
        "order": Key("string or array of strings", "", f'"{CouplingOrder.GAUSS_SEIDEL.value}"',
                     f"coupling order of the co-simulation checks: {_names(o.value for o in CouplingOrder)}; "
                     "a list multiplies the group"),
        "parameters": Key("table: name = number or array", "kg, m, m/s^2", "the FMU's",
                          "plant parameters (m1 m2 m3 l1 l2 g); every list multiplies the group (cross product)"),
        "initial": Key("table: name = number or array", "m, rad, m/s, rad/s", "all zero",
                       "initial state (x theta1 theta2 v omega1 omega2); lists multiply"),
        "controller_parameters": Key("table: name = number or array", "the FMU's", "the controller's",
                                     "controller start values, e.g. { x_ref = 1.0 } (m); lists multiply"),
        "inputs": Key("table: name = number or array", "N, N m", "all zero",
                      "constant plant inputs (F T1 T2); lists multiply"),
        "step_input": Key("table", "", "none", "a step of the plant inputs, for the truth checks only (below)"),
        "disturbances": Key("array of tables", "", "[]",
                            "additive input disturbances of the co-simulation checks (below)"),
        "saturations": Key("array of tables", "", "[]", "input limits of the co-simulation checks (below)"),
        "noise": Key("table", "", "none", "seeded sensor noise of the co-simulation checks (below)"),
        "steps": Key("array of numbers", "s", "required by step_size_study",
                     "communication steps of step_size_study, at least two"),
        "tolerances": Key("table", "", "the campaign's", "this group's tolerances, as [tolerances]"),
        "cases": Key("array of tables", "", "one case: the group as given",
                     "explicit combinations instead of (or on top of) the cross product (below)"),
    }),
    "cases entry": (f'[[scenarios]]\nname = "probe"\nchecks = ["audit"]\ncases = [{{ {PROBE_KEY} = 1 }}]\n', {
        "name": Key("string", "", "from its values", "the case's name in the scenario label"),
        "parameters": Key("table of numbers", "kg, m, m/s^2", "the group's", "plant parameters of this case"),
        "initial": Key("table of numbers", "m, rad, m/s, rad/s", "the group's", "initial state of this case"),
        "controller_parameters": Key("table of numbers", "the FMU's", "the group's",
                                     "controller start values of this case"),
        "inputs": Key("table of numbers", "N, N m", "the group's", "constant plant inputs of this case"),
    }),
    "step_input": (f'[[scenarios]]\nname = "probe"\nchecks = ["trajectory"]\n'
                   f'step_input = {{ time = 1.0, {PROBE_KEY} = 1 }}\n', {
        "time": Key("number", "s", "required", "when the inputs change from before to after"),
        "before": Key("table of numbers", "N, N m", "{}", "plant inputs before time (F T1 T2)"),
        "after": Key("table of numbers", "N, N m", "{}", "plant inputs from time on"),
    }),
    "disturbances entry": (f'[[scenarios]]\nname = "probe"\nchecks = ["closed_loop"]\ndisturbances = '
                           f'[{{ target = "plant.F", time = 1.0, magnitude = 1.0, {PROBE_KEY} = 1 }}]\n', {
        "target": Key("string", "", "required", "the input signal, \"plant.INPUT\" or \"controller.INPUT\""),
        "time": Key("number", "s", "required", "when it starts (in the step containing that time)"),
        "magnitude": Key("number", "the input's (step), the input's times s (impulse)", "required",
                         "a step adds magnitude from time on; an impulse adds magnitude / step_size for one step"),
        "kind": Key("string", "", f'"{DisturbanceKind.STEP.value}"', f"{_names(k.value for k in DisturbanceKind)}"),
    }),
    "saturations entry": (f'[[scenarios]]\nname = "probe"\nchecks = ["closed_loop"]\nsaturations = '
                          f'[{{ target = "plant.F", lower = -1.0, upper = 1.0, {PROBE_KEY} = 1 }}]\n', {
        "target": Key("string", "", "required", "the input signal, e.g. \"plant.F\""),
        "lower": Key("number", "the input's", "required", "lower limit (N for F)"),
        "upper": Key("number", "the input's", "required", "upper limit, not below lower"),
    }),
    "noise": (f'[[scenarios]]\nname = "probe"\nchecks = ["closed_loop"]\n'
              f'noise = {{ standard_deviations = {{}}, {PROBE_KEY} = 1 }}\n', {
        "seed": Key("integer", "", "0", "seed of the generator: the same seed gives the same noise"),
        "standard_deviations": Key("table: signal = number", "the signal's", "required",
                                   "measured output -> standard deviation, e.g. { \"plant.theta1\" = 1e-3 } (rad)"),
    }),
}

_KNOWN = re.compile(rf"{PROBE_KEY}: (?:unknown key \(known|no tolerance to set \(settable): ([^;)]*)")


def accepted_keys(table: str) -> list[str]:
    """The keys the campaign parser accepts in ``table`` (a key of :data:`TABLES`), from the
    message it gives for an unknown key there."""
    probe = TABLES[table][0]
    with tempfile.TemporaryDirectory(prefix="dipc-campaign-probe-") as folder:
        path = Path(folder) / "probe.toml"
        path.write_text(probe)
        try:
            campaign.load_campaign(path)
        except campaign.CampaignError as error:
            for problem in error.problems:
                if match := _KNOWN.search(problem):
                    return [key.strip() for key in match.group(1).split(",")]
    raise RuntimeError(f"the campaign parser did not report the unknown key in {table}: the probe needs updating")


def render() -> str:
    """The reference as Markdown."""
    lines = ["# Campaign file reference", "",
             "<!-- generated by `python -m validation.campaign_reference` from the campaign parser; do not edit -->",
             "", "A campaign is one TOML file, run by `dipc campaign FILE` (`validation/campaigns/default.toml` is "
             "the demo's). It names the FMUs (plants and controllers), then lists groups of scenarios; every "
             "list in a group's `parameters`, `initial`, `controller_parameters`, `inputs` or `order` multiplies "
             "the group (cross product), and `cases` lists explicit combinations. Loading checks the whole file "
             "and lists every problem with its location (exit status 2). Keys not listed here are refused. "
             "Units are SI.", ""]
    for table, (_, keys) in TABLES.items():
        lines += [f"## {table}", "", "| key | type | unit | default | meaning |", "| --- | --- | --- | --- | --- |"]
        for name in accepted_keys(table):
            key = keys[name]
            cells = [f"`{name}`", key.type, key.unit or "-", key.default, key.meaning]
            lines.append("| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |")
        lines.append("")
    lines += ["The co-simulation keys (`controllers`, `controller_parameters`, `order`, `disturbances`, "
              "`saturations`, `noise`) apply to the checks closed_loop and step_size_study, `step_input` to the "
              "truth checks; given to a group without such a check they are reported, not ignored.", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    REFERENCE_FILE.parent.mkdir(parents=True, exist_ok=True)
    REFERENCE_FILE.write_text(render())
    print(f"wrote {REFERENCE_FILE}", file=sys.stderr)
