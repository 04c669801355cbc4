"""Run a co-simulation in OSP libcosim (libcosimpy), in a process of its own: libcosim is native
code that may crash on an FMU it cannot handle, and the test must outlive that.

Usage: ``python libcosim_run.py REQUEST.json RESULT.json``. The request holds ``step`` and
``stop`` (s), and either ``ssp`` (a path: libcosim reads the system from it) or ``components``
(``{name: {"fmu": path, "start": {variable: value}}}``) with ``connections``
(``[["plant.x", "controller.x"], ...]``); ``record`` lists the signals ``"component.variable"``
to record. The result holds ``time`` (s) and each recorded signal at every communication point
libcosim observes, ``0 .. stop - step`` (its time-series observer samples before each step).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

NANOSECONDS = 1_000_000_000  # libcosim's time unit


def run(request: dict) -> dict:
    from fmpy import read_model_description
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    step = int(round(request["step"] * NANOSECONDS))
    if "ssp" in request:
        execution = CosimExecution.from_ssp_file(str(Path(request["ssp"]).resolve()), step_size=step)
        names = {s.name.decode(): s.index for s in execution.slave_infos()}
        fmus = {name: Path(request["ssp_fmus"][name]) for name in names}
    else:
        execution = CosimExecution.from_step_size(step_size=step)
        names, fmus = {}, {}
        for name, component in request["components"].items():
            fmus[name] = Path(component["fmu"]).resolve()
            names[name] = execution.add_local_slave(CosimLocalSlave(fmu_path=str(fmus[name]), instance_name=name))
    references = {name: {v.name: v.valueReference for v in read_model_description(str(path)).modelVariables}
                  for name, path in fmus.items()}

    def index_and_reference(signal: str) -> tuple[int, int]:
        component, variable = signal.split(".", 1)
        return names[component], references[component][variable]

    for name, component in request.get("components", {}).items():
        for variable, value in component["start"].items():
            execution.real_initial_value(names[name], references[name][variable], float(value))
    for source, target in request.get("connections", []):
        if execution.connect_real_variables(*index_and_reference(source), *index_and_reference(target)) != 0:
            raise RuntimeError(f"libcosim refused the connection {source} -> {target}")
    observer = CosimObserver.create_time_series()
    execution.add_observer(observer)
    for signal in request["record"]:
        observer.start_time_series(*index_and_reference(signal), CosimVariableType.REAL)
    if not execution.simulate_until(target_time=int(round(request["stop"] * NANOSECONDS))):
        raise RuntimeError(f"libcosim stopped: {execution.status()}")
    samples = int(round(request["stop"] / request["step"])) + 1
    result = {}
    for signal in request["record"]:
        times, _, values = observer.time_series_real_samples(*index_and_reference(signal), from_step=0,
                                                             sample_count=samples)
        result["time"] = [t / NANOSECONDS for t in times]
        result[signal] = list(values)
    return result


if __name__ == "__main__":
    request_path, result_path = sys.argv[1:3]
    Path(result_path).write_text(json.dumps(run(json.loads(Path(request_path).read_text()))))
