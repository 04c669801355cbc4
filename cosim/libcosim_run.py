"""One closed loop in OSP libcosim (libcosimpy), as a user's script runs it: the benchmark's
other side (:mod:`cosim.native_bench`).

Run as a file, not as a module of the suite: ``python cosim/libcosim_run.py REQUEST.json
RESULT.json``. It imports only libcosimpy and the standard library (the model descriptions read
with ``zipfile`` and ``ElementTree``), so its start-up is libcosim's own, not the suite's. The
request holds ``step`` and ``stop`` (s), ``components`` (``{name: {"fmu": path, "start":
{variable: value}}}``), ``connections`` (``[[source, target], ...]``), ``record`` (signals
``"component.variable"``) and ``csv`` (a path, or null: nothing recorded). With ``csv`` every
recorded signal is kept at every communication point (a time-series observer holding all of
them) and written with ``time`` as CSV, each value as ``repr`` (exact). The result holds the
seconds of each phase: ``imports``, ``setup``, ``simulate`` (``simulate_until`` alone) and
``write``.
"""
from __future__ import annotations

import csv
import json
import sys
import time
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

NANOSECONDS = 1_000_000_000  # libcosim's time unit


def value_references(fmu: str) -> dict[str, int]:
    """Every variable's value reference, from the FMU's model description."""
    with zipfile.ZipFile(fmu) as archive:
        root = ET.fromstring(archive.read("modelDescription.xml"))
    return {variable.get("name"): int(variable.get("valueReference"))
            for variable in root.iter() if variable.tag in ("ScalarVariable", "Float64") and variable.get("name")}


def run(request: dict) -> dict:
    """Run ``request`` (see the module docstring); the seconds of each phase."""
    started = time.perf_counter()
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    imported = time.perf_counter()
    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_step_size(step_size=int(round(request["step"] * NANOSECONDS)))
    indices, references = {}, {}
    for name, component in request["components"].items():
        indices[name] = execution.add_local_slave(CosimLocalSlave(fmu_path=component["fmu"], instance_name=name))
        references[name] = value_references(component["fmu"])
        for variable, value in component["start"].items():
            execution.real_initial_value(indices[name], references[name][variable], float(value))

    def signal(name: str) -> tuple[int, int]:
        component, variable = name.split(".", 1)
        return indices[component], references[component][variable]

    for source, target in request["connections"]:
        if execution.connect_real_variables(*signal(source), *signal(target)) != 0:
            raise RuntimeError(f"libcosim refused the connection {source} -> {target}")
    samples = int(round(request["stop"] / request["step"])) + 1
    observer, columns = None, {}
    if request["csv"]:
        observer = CosimObserver.create_time_series(buffer_size=samples)  # every sample, not the last 10,000
        execution.add_observer(observer)
        for name in request["record"]:
            observer.start_time_series(*signal(name), CosimVariableType.REAL)
    set_up = time.perf_counter()
    if not execution.simulate_until(target_time=int(round(request["stop"] * NANOSECONDS))):
        raise RuntimeError(f"libcosim stopped: {execution.status()}")
    simulated = time.perf_counter()
    if observer is not None:
        for name in request["record"]:
            times, _, values = observer.time_series_real_samples(*signal(name), from_step=0, sample_count=samples)
            columns["time"] = [t / NANOSECONDS for t in times]
            columns[name] = values
        with open(request["csv"], "w", newline="") as file:
            writer = csv.writer(file)
            writer.writerow(columns)
            writer.writerows(zip(*(map(repr, values) for values in columns.values())))
    written = time.perf_counter()
    return {"imports": imported - started, "setup": set_up - imported, "simulate": simulated - set_up,
            "write": written - simulated, "rows": len(columns["time"]) if observer is not None else 0}


if __name__ == "__main__":
    request_path, result_path = sys.argv[1:3]
    Path(result_path).write_text(json.dumps(run(json.loads(Path(request_path).read_text()))))
