"""Running one FMU to the end of its DefaultExperiment (Co-Simulation) and recording signals.

Meant to run in a child process (:func:`validation.library_suites.isolation.run_isolated`): an
FMU that crashes or hangs there is that FMU's result.
"""
from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass, field

import numpy as np

#: Output interval when the FMU's DefaultExperiment gives none: csv-compare's references of the
#: MSL have about 500 intervals, as have the tools' default result files.
DEFAULT_INTERVALS = 500
#: A run counts as reaching StopTime when its last sample is this close, relative to max(1, |StopTime|):
#: the communication grid accumulates round-off of order 1e-15 per step.
STOP_TIME_SLACK = 1e-9


@dataclass(frozen=True)
class SimulationRun:
    """The outcome of :func:`simulate_to_stop_time`, plain data for the process boundary.

    ``stage`` is "completed" (StopTime reached, no error), "load" (the FMU's model description
    does not read or validate: the FMU is broken, the model was not refused), "initialisation"
    (the FMU failed before its first communication step) or "simulation" (it failed or stopped
    after).
    ``signals`` maps each recorded name to its samples at ``time``; ``missing`` lists the
    requested names the FMU does not have.
    """

    stage: str
    message: str
    stop_time: float
    reached_time: float | None
    time: np.ndarray
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)

    @property
    def completed(self) -> bool:
        """True when the run reached StopTime without an error."""
        return self.stage == "completed"


def simulate_to_stop_time(fmu_path: str, signal_names: list[str]) -> SimulationRun:
    """Simulate ``fmu_path`` as Co-Simulation from its DefaultExperiment's StartTime to StopTime
    at its Tolerance, communicating every StepSize (else (StopTime - StartTime) / 500), recording
    ``signal_names``.

    The FMU's log (an assertion's message, a solver's error) is captured and returned as the
    message of a failed run: an FMU that stops early because an assertion failed (FMI 2 returns
    Discard and terminates, fmpy then ends the run quietly) is a failed run like one that raises.
    """
    import fmpy

    try:
        description = fmpy.read_model_description(fmu_path)
    except Exception as error:  # a schema-invalid modelDescription.xml: this FMU's result
        return SimulationRun("load", f"{type(error).__name__}: {error}", float("nan"), None, np.empty(0))
    experiment = description.defaultExperiment
    start = float(experiment.startTime) if experiment and experiment.startTime is not None else 0.0
    stop = float(experiment.stopTime) if experiment and experiment.stopTime is not None else 1.0
    tolerance = float(experiment.tolerance) if experiment and experiment.tolerance is not None else None
    interval = (float(experiment.stepSize) if experiment and experiment.stepSize is not None
                else (stop - start) / DEFAULT_INTERVALS)
    known = {variable.name for variable in description.modelVariables}
    recorded = [name for name in signal_names if name in known]
    missing = [name for name in signal_names if name not in known]
    steps_done = []

    def step_finished(time, _recorder) -> bool:
        steps_done.append(time)
        return True

    log = io.StringIO()
    error = None
    result = None
    with contextlib.redirect_stdout(log):  # fmpy's default logger prints the FMU's messages
        try:
            result = fmpy.simulate_fmu(fmu_path, fmi_type="CoSimulation", start_time=start, stop_time=stop,
                                       relative_tolerance=tolerance, output_interval=interval,
                                       output=recorded, step_finished=step_finished)
        except Exception as raised:  # the FMU's failure is this run's result
            error = raised
    logged = log.getvalue().strip()
    reached = float(steps_done[-1]) if steps_done else None
    if result is not None:
        time = np.asarray(result["time"], dtype=float)
        signals = {name: np.asarray(result[name], dtype=float) for name in recorded}
        reached = float(time[-1]) if time.size else reached
    else:
        time, signals = np.empty(0), {}
    reached_stop = reached is not None and abs(reached - stop) <= STOP_TIME_SLACK * max(1.0, abs(stop))
    if error is None and reached_stop:
        return SimulationRun("completed", logged, stop, reached, time, signals, missing)
    stage = "initialisation" if not steps_done else "simulation"
    if error is not None:
        message = f"{type(error).__name__}: {error}"
    else:
        message = f"stopped at t = {reached:.6g} s before StopTime = {stop:g} s"
    if logged:
        message += f"; the FMU logged: {logged}"
    return SimulationRun(stage, message, stop, reached, time, signals, missing)
