"""The co-simulation master: fixed communication step, Gauss–Seidel or Jacobi coupling.

Every value exchanged between FMUs lives in one array, the *signal bus*: each component writes
its outputs into its own slice with one get call, and a component whose inputs are a contiguous,
unmodified run of the bus reads them straight from it with one set call. Only components with a
modified input (delay, noise, disturbance, saturation) get their own input buffer, gathered and
modified in a few vectorised operations. The stepping loop is then a fixed list of calls
(get / prepare and set / step), each a raw FMI function with its ctypes arguments prepared
once, so each step does only the calls it must and converts nothing. When every FMU is native
code, the same list runs in C (:mod:`cosim.native_loop`), entered once per run, with the same
results to the last bit.
"""
from __future__ import annotations

import tempfile
import time
from ctypes import c_double
from dataclasses import dataclass, field, replace
from pathlib import Path

from typing import TYPE_CHECKING

import numpy as np

from .config import Connection, CouplingOrder, DisturbanceKind, Scenario, SystemConfig, split_signal
from fmu.files import write_atomically

from . import native_loop
from .errors import CosimConfigError, DivergenceError, FmuCallError
from .instance import WARNING_STATUS, FmuInstance, LoopCall, value_references
from .pool import InstancePool
from .wiring import resolve_connections

if TYPE_CHECKING:
    import pandas as pd

TIME_COLUMN = "time"


@dataclass
class _InputPlan:
    """How one component's inputs are fed each step."""

    component: str
    variables: list[str]  # input variables, in the order of ``bus_indices``
    bus_indices: np.ndarray  # where each input's base value sits in the bus; unconnected
    # inputs a scenario modifies read their start value from constant slots past the outputs
    delayed: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.intp))  # positions
    additive: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.intp))  # positions
    additive_table: np.ndarray | None = None  # (step_count, len(additive)): noise + disturbances
    saturated: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.intp))  # positions
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    previous: np.ndarray | None = None  # delayed inputs: values of the previous step

    @property
    def is_modified(self) -> bool:
        return bool(len(self.delayed) or len(self.additive) or len(self.saturated))

    @property
    def reads_bus_directly(self) -> bool:
        """True when the inputs are a contiguous run of the bus in order and unmodified."""
        indices = self.bus_indices
        return (not self.is_modified and len(indices) > 0
                and np.array_equal(indices, np.arange(indices[0], indices[0] + len(indices))))


class CoSimulation:
    """A configured co-simulation; use :meth:`run`, or :func:`simulate` for one call.

    Parameters
    ----------
    system : SystemConfig
        Components and connections.
    scenario : Scenario
        Time grid, coupling order and signal modifications.

    Notes
    -----
    Recorded rows are FMI communication points: row ``k`` holds every output as read at
    ``t_k``. For a co-simulation controller that is the value it produced in its step ending at
    ``t_k``. Inputs a scenario modifies are also recorded, as the value held over
    ``[t_k, t_k + h)`` (the last row has none, NaN).

    After :meth:`run`, ``loop_seconds`` is the wall-clock time of the stepping loop alone
    (without loading, initialisation and building the frame), for benchmarks, and
    ``ran_natively`` says whether it ran in C.

    ``native``: None runs the loop in C when every FMU allows it (Co-Simulation, not a
    PythonFMU), else in Python; False always in Python; True in C or not at all
    (:class:`CosimConfigError` naming the components that prevent it).

    With a ``pool`` (:class:`~cosim.pool.InstancePool`), the FMU instances come from it and
    go back to it at :meth:`close`, reset for the next co-simulation instead of freed.
    """

    def __init__(self, system: SystemConfig, scenario: Scenario, pool: InstancePool | None = None,
                 native: bool | None = None):
        self.system, self.scenario = system, scenario
        self._pool = pool
        self._native = native
        self.ran_natively = False
        self._unzip_root = None if pool else tempfile.TemporaryDirectory(prefix="dipc-cosim-")
        self.instances: dict[str, FmuInstance] = {}
        self.loop_seconds: float | None = None
        self._completed = False
        self._partial: tuple[np.ndarray, dict, int] | None = None  # (values, applied, rows) of a run
        self._native_failed_step = 0  # the step a failing native loop stopped in
        try:
            for component in system.components:
                self.instances[component.name] = (
                    pool.acquire(component) if pool
                    else FmuInstance(component, Path(self._unzip_root.name) / component.name))
            self.connections: list[Connection] = resolve_connections(system, self.instances)
            self.scenario = self._in_fmu_names(scenario)
            self._layout_bus()
            self._plan_inputs()
        except BaseException:
            self.close()
            raise

    # ---------------------------------------------------------------------------------------
    # layout, prepared once

    def _layout_bus(self) -> None:
        """Place every recorded output in the bus, each source's slice grouped by target so that
        a component fed by one source reads a contiguous run."""
        component_order = {c.name: i for i, c in enumerate(self.system.components)}
        first_target: dict[str, int] = {}
        for connection in self.connections:
            order = component_order[split_signal(connection.target)[0]]
            first_target[connection.source] = min(order, first_target.get(connection.source, order))
        for signal in self.scenario.extra_outputs:
            component, variable = split_signal(signal)
            self._instance(component, signal).recorded_reference(variable)
            first_target.setdefault(signal, len(component_order))  # recorded only: slice end
        self.bus_signals: list[str] = []
        self._getters: dict[str, tuple[int, np.ndarray]] = {}  # component -> (offset, vrs)
        for component in self.system.components:
            own = sorted((s for s in first_target if split_signal(s)[0] == component.name),
                         key=lambda s: first_target[s])
            if own:
                instance = self.instances[component.name]
                vrs = [instance.recorded_reference(split_signal(s)[1]) for s in own]
                self._getters[component.name] = (len(self.bus_signals), value_references(vrs))
                self.bus_signals.extend(own)
        self.bus_index = {signal: i for i, signal in enumerate(self.bus_signals)}

    def _in_fmu_names(self, scenario: Scenario) -> Scenario:
        """``scenario`` with every signal in its FMU's own variable names: a scenario may name a
        signal by a component's alias, while connections and the record use the FMU's names."""
        def fmu_signal(signal: str) -> str:
            component, variable = split_signal(signal)
            return f"{component}.{self._instance(component, signal).variable(variable).name}"

        noise = scenario.noise and replace(scenario.noise, standard_deviations={
            fmu_signal(signal): deviation for signal, deviation in scenario.noise.standard_deviations.items()})
        return replace(scenario, noise=noise,
                       disturbances=tuple(replace(d, target=fmu_signal(d.target)) for d in scenario.disturbances),
                       saturations=tuple(replace(s, target=fmu_signal(s.target)) for s in scenario.saturations),
                       delayed_inputs=tuple(map(fmu_signal, scenario.delayed_inputs)),
                       extra_outputs=tuple(map(fmu_signal, scenario.extra_outputs)))

    def _instance(self, component: str, signal: str) -> FmuInstance:
        try:
            return self.instances[component]
        except KeyError:
            raise CosimConfigError(f"signal {signal!r}: no component {component!r}") from None

    def _plan_inputs(self) -> None:
        """Decide, per component, which inputs are set each step, from where, and how modified."""
        scenario = self.scenario
        source_of = {c.target: c.source for c in self.connections}
        self._check_modified_signals(source_of)
        additive = self._additive_columns(source_of)
        limits = {s.target: s for s in scenario.saturations}
        self._inputs: list[_InputPlan] = []
        constant_values: list[float] = []
        for component in self.system.components:
            prefix = component.name + "."
            signals = [s for s in source_of if s.startswith(prefix)]
            indices = [self.bus_index[source_of[s]] for s in signals]
            for signal in sorted(s for s in {*additive, *limits} if s.startswith(prefix) and s not in source_of):
                signals.append(signal)
                indices.append(len(self.bus_signals) + len(constant_values))
                constant_values.append(self.instances[component.name].start_value(split_signal(signal)[1]))
            if not signals:
                continue
            order = np.argsort(indices, kind="stable")  # bus order: contiguous runs read directly
            signals = [signals[i] for i in order]

            def positions(chosen) -> np.ndarray:
                return np.array([i for i, s in enumerate(signals) if s in chosen], dtype=np.intp)

            plan = _InputPlan(component.name, [split_signal(s)[1] for s in signals],
                              np.asarray(indices, dtype=np.intp)[order], delayed=positions(scenario.delayed_inputs),
                              additive=positions(additive), saturated=positions(limits))
            if len(plan.additive):
                plan.additive_table = np.column_stack([additive[signals[i]] for i in plan.additive])
            plan.lower = np.array([limits[signals[i]].lower for i in plan.saturated])
            plan.upper = np.array([limits[signals[i]].upper for i in plan.saturated])
            self._inputs.append(plan)
        self._constant_values = np.asarray(constant_values, dtype=float)

    def _check_modified_signals(self, source_of: dict[str, str]) -> None:
        scenario = self.scenario
        for target in {d.target for d in scenario.disturbances} | {s.target for s in scenario.saturations} | set(
                scenario.delayed_inputs):
            component, variable = split_signal(target)
            self._instance(component, target).real_reference(variable, "input")
        for signal in scenario.delayed_inputs:
            if signal not in source_of:
                raise CosimConfigError(f"delayed input {signal} is not connected, so there is nothing to delay")
        fed = set(source_of.values())
        for signal in (scenario.noise.standard_deviations if scenario.noise else {}):
            if signal not in fed:
                raise CosimConfigError(f"noise on {signal}, which feeds no input")

    def _additive_columns(self, source_of: dict[str, str]) -> dict[str, np.ndarray]:
        """Input signal -> value added in each step: the noise of the measured signal feeding
        it (one sensor: every input it feeds sees the same sample) plus its disturbances."""
        step_count = self.scenario.step_count
        noise = self._noise_table(step_count)
        columns = {target: noise[source] for target, source in source_of.items() if source in noise}
        for disturbance in self.scenario.disturbances:
            previous = columns.get(disturbance.target, np.zeros(step_count))
            columns[disturbance.target] = previous + self._disturbance_column(disturbance, step_count)
        return columns

    def _noise_table(self, step_count: int) -> dict[str, np.ndarray]:
        """One seeded noise sequence per measured signal, drawn in a fixed (sorted) order so the
        same seed gives the same noise whatever the order of the configuration."""
        if self.scenario.noise is None:
            return {}
        standard_deviations = self.scenario.noise.standard_deviations
        generator = np.random.default_rng(self.scenario.noise.seed)
        return {signal: generator.normal(0.0, standard_deviations[signal], step_count)
                for signal in sorted(standard_deviations)}

    def _disturbance_column(self, disturbance, step_count: int) -> np.ndarray:
        """Additive value per step; the disturbance starts in the step containing its time."""
        scenario = self.scenario
        first_step = int(np.floor((disturbance.time - scenario.start_time) / scenario.step_size + 1e-9))
        column = np.zeros(step_count)
        if disturbance.kind is DisturbanceKind.STEP:
            column[max(first_step, 0):] = disturbance.magnitude
        elif 0 <= first_step < step_count:
            column[first_step] = disturbance.magnitude / scenario.step_size
        return column

    # ---------------------------------------------------------------------------------------
    # actions

    def _build_transfers(self, bus: np.ndarray, applied: dict[str, np.ndarray]) -> tuple[
            dict[str, LoopCall], dict[str, LoopCall], dict[str, LoopCall]]:
        """Return, by component, the output getters, the input feeders of the loop (prepare and
        set) and those of initialisation (set only); the instances must be instantiated."""
        getters = {name: self.instances[name].getter(vrs, bus, offset)
                   for name, (offset, vrs) in self._getters.items()}
        feeders, initial_feeders = {}, {}
        for plan in self._inputs:
            instance = self.instances[plan.component]
            vrs = value_references([instance.real_reference(n, "input") for n in plan.variables])
            if plan.reads_bus_directly:
                feeders[plan.component] = initial_feeders[plan.component] = instance.setter(
                    vrs, bus, int(plan.bus_indices[0]))
            else:
                buffer = np.empty(len(vrs))
                set_inputs = instance.setter(vrs, buffer, 0)
                record = np.full((self.scenario.step_count + 1, len(vrs)), np.nan)
                applied[plan.component] = record
                plan.previous = np.empty(len(plan.delayed))  # filled once initialised, in place
                feeders[plan.component] = _modifying_feeder(plan, bus, buffer, record, set_inputs)
                initial_feeders[plan.component] = _gathering_feeder(plan.bus_indices, bus, buffer, set_inputs)
        return getters, feeders, initial_feeders

    def _step_calls(self, getters, feeders, steppers) -> list[LoopCall]:
        """The calls of one communication step, in order.

        Every output is read once per step, as late as possible: right after its component
        steps if a later component (Gauss–Seidel) needs it, otherwise at the end of the step,
        ready for the record and the next step.
        """
        names = [c.name for c in self.system.components]
        calls: list[LoopCall] = []
        if self.scenario.order is CouplingOrder.JACOBI:
            calls += [feeders[n] for n in names if n in feeders]
            calls += [steppers[n] for n in names]
            calls += [getters[n] for n in names if n in getters]
            return calls
        readers = {n: {split_signal(c.target)[0] for c in self.connections if split_signal(c.source)[0] == n}
                   for n in names}
        fetched = set()
        for position, name in enumerate(names):
            if name in feeders:
                calls.append(feeders[name])
            calls.append(steppers[name])
            if name in getters and readers[name] & set(names[position + 1:]):
                calls.append(getters[name])
                fetched.add(name)
        calls += [getters[n] for n in names if n in getters and n not in fetched]
        return calls

    # ---------------------------------------------------------------------------------------
    # running

    def run(self) -> pd.DataFrame:
        """Initialise every FMU, step to the stop time and return the recorded signals.

        Returns
        -------
        pandas.DataFrame
            Column ``time`` (s), one column per output in the bus (``"plant.x"``,
            ``"controller.F"``, ...) and one per modified input (``"plant.F"`` as applied).
        """
        return self.run_recording().to_frame()

    def run_recording(self) -> Recording:
        """:meth:`run`, returning the same columns as a :class:`Recording` (no pandas: importing
        it costs ``dipc simulate`` a quarter of a second)."""
        if self.loop_seconds is not None:
            raise RuntimeError("a CoSimulation runs once; create a new one (or call simulate) for another run")
        scenario = self.scenario
        step_count, start_time, step_size = scenario.step_count, scenario.start_time, scenario.step_size
        bus = np.concatenate([np.zeros(len(self.bus_signals)), self._constant_values])
        outputs = bus[:len(self.bus_signals)]  # a view: the record copies from it
        applied: dict[str, np.ndarray] = {}
        # The recording's final column-major block (see _recording): the loop records the bus
        # into its columns in place, and no copy of the whole run is made afterwards.
        values = np.empty((step_count + 1, 1 + len(self.bus_signals) + self._modified_input_count()), order="F")
        record = values[:, 1:1 + len(self.bus_signals)]

        for instance in self.instances.values():
            instance.enter_initialisation(start_time, scenario.stop_time, scenario.relative_tolerance)
        getters, feeders, initial_feeders = self._build_transfers(bus, applied)
        # Outputs pass to inputs in initialisation mode, in system order, so a controller's
        # first output already acts on the plant's initial state.
        for name in self.instances:
            for getter in getters.values():
                getter.run(start_time)
            if name in initial_feeders:
                initial_feeders[name].run(start_time)
        for instance in self.instances.values():
            instance.exit_initialisation()
        for getter in getters.values():
            getter.run(start_time)
        record[0] = outputs
        for plan in self._inputs:
            if len(plan.delayed):
                plan.previous[:] = bus[plan.bus_indices[plan.delayed]]

        clock = c_double(start_time)  # the communication point, read by every step call
        steppers = {name: instance.stepper(step_size, clock) for name, instance in self.instances.items()}
        loop_calls = self._step_calls(getters, feeders, steppers)
        self.ran_natively = self._runs_natively(loop_calls)
        self.loop_seconds = 0.0  # marks the instances as used, even if the loop fails
        self._partial = (values, applied, 1)  # the rows recorded so far, should the run fail
        loop_start = time.perf_counter()
        step_index = 0
        try:
            if self.ran_natively:
                self._run_native(loop_calls, outputs, record)
            else:
                calls = [(call.function, call.arguments) for call in loop_calls]
                for step_index in range(step_count):
                    clock.value = start_time + step_index * step_size  # no accumulated rounding
                    for function, arguments in calls:
                        if (status := function(*arguments)) > WARNING_STATUS:
                            failed = next(c for c in loop_calls if c.function is function and c.arguments is arguments)
                            failed.instance.fail_on_status(failed.name, status, clock.value)
                    record[step_index + 1] = outputs
        except BaseException:
            if self.ran_natively:
                step_index = self._native_failed_step
            self._partial = (values, applied, step_index + 1)  # the failing step recorded nothing
            raise
        self.loop_seconds = time.perf_counter() - loop_start
        finite_rows = self._finite_rows(record)
        if finite_rows <= step_count:
            self._partial = (values, applied, finite_rows)
            self._raise_divergence(record, finite_rows)
        self._completed = True
        return self._recording(values, applied)

    def _runs_natively(self, loop_calls: list[LoopCall]) -> bool:
        """Whether the loop runs in C: as asked, where every call has a native form."""
        if self._native is False:
            return False
        python_only = sorted({call.instance.component.name for call in loop_calls if not call.native})
        if python_only and self._native:
            raise CosimConfigError(f"the native loop needs native Co-Simulation FMUs; {', '.join(python_only)} "
                                   "must run in Python (a PythonFMU or Model Exchange)")
        if python_only:
            return False
        native_loop.library()  # compiled at first use and loaded before the loop is timed
        return True

    def _run_native(self, loop_calls: list[LoopCall], outputs: np.ndarray, record: np.ndarray) -> None:
        """The stepping loop in C; a failing call raises as it would in the Python loop."""
        scenario = self.scenario
        owners = [call for call in loop_calls for _ in call.native]  # native call index -> its LoopCall
        failure = native_loop.run([native for call in loop_calls for native in call.native], scenario.step_count,
                                  scenario.start_time, scenario.step_size, outputs, record)
        if failure is None:
            return
        call_index, step_index, status, terminate = failure
        self._native_failed_step = step_index  # for the partial result
        failed, time_of_failure = owners[call_index], scenario.start_time + step_index * scenario.step_size
        if terminate:
            raise FmuCallError(failed.instance.path, failed.name, status, time_of_failure, "the FMU asked to terminate",
                               failed.instance.recent_log_lines())
        failed.instance.fail_on_status(failed.name, status, time_of_failure)

    @staticmethod
    def _finite_rows(record: np.ndarray) -> int:
        """How many leading rows hold only finite values (one vectorised pass after the loop,
        rather than a check per step: an FMU that keeps stepping with non-finite outputs is
        caught all the same, with the time)."""
        if np.isfinite(record.sum()):  # a NaN or an infinity makes the sum so: one cheap pass for the usual run
            return len(record)
        finite = np.isfinite(record).all(axis=1)
        return len(record) if finite.all() else int(np.argmin(finite))

    def _raise_divergence(self, record: np.ndarray, first_row: int) -> None:
        """Raise :class:`DivergenceError` for the first row with a NaN or infinite output."""
        signals = [self.bus_signals[i] for i in np.flatnonzero(~np.isfinite(record[first_row]))]
        raise DivergenceError(self.scenario.start_time + first_row * self.scenario.step_size, signals)

    def partial_result(self) -> pd.DataFrame | None:
        """After :meth:`run` failed part-way: the rows recorded up to the failure (a diverged
        run: up to the last finite row), as :meth:`run` would return them; else None."""
        partial = self.partial_recording()
        return None if partial is None else partial.to_frame()

    def partial_recording(self) -> Recording | None:
        """:meth:`partial_result` as a :class:`Recording`."""
        if self._completed or self._partial is None:
            return None
        values, applied, rows = self._partial
        recording = self._recording(values, applied)
        return Recording(recording.columns, recording.values[:rows])

    def _modified_input_count(self) -> int:
        """How many inputs are recorded as applied (those a modifier changes)."""
        return sum(len(plan.variables) for plan in self._inputs if not plan.reads_bus_directly)

    def _recording(self, values: np.ndarray, applied: dict[str, np.ndarray]) -> Recording:
        """The recording in ``values``, the column-major block whose bus columns the loop
        filled: time first, then the bus, then the applied inputs (filled here).

        Column-major is the layout of a pandas frame (Recording.to_frame hands the block over
        as it is) and of Arrow columns, so neither copies it again."""
        scenario = self.scenario
        names = [TIME_COLUMN, *self.bus_signals]
        values[:, 0] = scenario.start_time + np.arange(scenario.step_count + 1) * scenario.step_size
        column = 1 + len(self.bus_signals)
        for plan in self._inputs:
            if plan.component in applied:
                names += [f"{plan.component}.{v}" for v in plan.variables]
                values[:, column:column + len(plan.variables)] = applied[plan.component]
                column += len(plan.variables)
        return Recording(names, values[:, :len(names)])

    def close(self) -> None:
        """Free every FMU instance and delete the extracted files, or give them back to the pool."""
        for instance in self.instances.values():
            if self._pool:
                self._pool.release(instance, healthy=self._completed)
            else:
                instance.close()
        if self._unzip_root:
            self._unzip_root.cleanup()

    def __enter__(self) -> "CoSimulation":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


def _gathering_feeder(bus_indices, bus, buffer, set_inputs: LoopCall) -> LoopCall:
    """Gather the inputs from the bus into their buffer and set them."""
    set_function, set_arguments = set_inputs.function, set_inputs.arguments

    def feed() -> int:
        np.take(bus, bus_indices, out=buffer)
        return set_function(*set_arguments)
    return LoopCall(feed, (), set_inputs.instance, set_inputs.name, keep_alive=(set_inputs,))


def _modifying_feeder(plan: _InputPlan, bus, buffer, record, set_inputs: LoopCall) -> LoopCall:
    """Gather, then delay, add noise and disturbances, saturate, record and set; called once
    per step, it counts the steps itself. Everything it needs is laid out here, full width, so a
    step allocates nothing."""
    bus_indices, delayed = plan.bus_indices, plan.delayed
    width = len(buffer)
    additive = None
    if len(plan.additive):
        additive = np.zeros((len(record), width))
        additive[:len(plan.additive_table), plan.additive] = plan.additive_table
    lower = upper = None
    if len(plan.saturated):
        lower, upper = np.full(width, -np.inf), np.full(width, np.inf)
        lower[plan.saturated], upper[plan.saturated] = plan.lower, plan.upper
    held = np.empty(len(delayed))
    set_function, set_arguments = set_inputs.function, set_inputs.arguments
    steps = iter(range(len(record)))
    native = set_inputs.native and (native_loop.modifier_call(
        bus, bus_indices, buffer, delayed, plan.previous, additive, lower, upper, record), *set_inputs.native)

    def feed() -> int:
        step_index = next(steps)
        np.take(bus, bus_indices, out=buffer)
        if len(delayed):
            np.take(buffer, delayed, out=held)  # this step's values, for the next step
            buffer[delayed] = plan.previous
            plan.previous[:] = held
        if additive is not None:
            np.add(buffer, additive[step_index], out=buffer)
        if lower is not None:
            np.clip(buffer, lower, upper, out=buffer)
        record[step_index] = buffer
        return set_function(*set_arguments)
    return LoopCall(feed, (), set_inputs.instance, set_inputs.name, native=native,
                    keep_alive=(set_inputs, additive, lower, upper, held))


@dataclass(frozen=True)
class Recording:
    """The signals of a run as one array: ``values[:, j]`` is the column named ``columns[j]``
    (``time`` in s first, then as :meth:`CoSimulation.run` names them)."""

    columns: list[str]
    values: np.ndarray  # rows x columns, column-major

    def __getitem__(self, column: str) -> np.ndarray:
        return self.values[:, self.columns.index(column)]

    def __len__(self) -> int:
        return len(self.values)

    def __contains__(self, column: str) -> bool:
        return column in self.columns

    def to_frame(self) -> pd.DataFrame:
        """The recording as a frame sharing its memory."""
        import pandas as pd

        return pd.DataFrame(self.values, columns=self.columns, copy=False)


def simulate(system: SystemConfig, scenario: Scenario, pool: InstancePool | None = None,
             native: bool | None = None) -> pd.DataFrame:
    """Run ``scenario`` on ``system`` and return the recorded signals (see :meth:`CoSimulation.run`);
    with a ``pool``, its loaded instances are reused; ``native`` as for :class:`CoSimulation`."""
    with CoSimulation(system, scenario, pool, native) as cosimulation:
        return cosimulation.run()


def encode_result(frame: pd.DataFrame | Recording, file_format: str) -> bytes:
    """``frame`` as the content of a ``"csv"`` or ``"parquet"`` file (no index column).

    Both go through Arrow. CSV: ten times faster than pandas' writer for a 10 s run at 1 ms,
    and every float written exactly (shortest round-trip form; a whole number without a decimal
    point, so a reader should read every column as float). Parquet: each column's bytes split
    into streams (BYTE_STREAM_SPLIT: the sign-and-exponent bytes of a sampled signal repeat)
    and LZ4-compressed, without statistics or dictionary, so the file is 61 % of the raw
    values at the encoding cost of writing them plainly. Measured on a 10 s closed loop at
    1 ms: snappy alone saves 15 % at twice the cost, a dictionary finds nothing to share and
    costs ten times the rest; and writing a megabyte into a file costs this machine about
    2.4 ms of CPU (the kernel's page cache), more than encoding it.
    """
    import pyarrow  # here: the command line needs it only to write a result

    if isinstance(frame, Recording):
        # Its float columns handed over as buffers: pyarrow.array and pyarrow.table import pandas
        # (to recognise its types), which costs dipc simulate a quarter of a second
        table = pyarrow.Table.from_arrays(
            [pyarrow.Array.from_buffers(pyarrow.float64(), len(frame),
                                        [None, pyarrow.py_buffer(np.ascontiguousarray(frame[name], dtype=np.float64))])
             for name in frame.columns], names=frame.columns)
    else:
        table = pyarrow.table({name: frame[name].to_numpy() for name in frame.columns})
    buffer = pyarrow.BufferOutputStream()
    if file_format == "parquet":
        import pyarrow.parquet

        pyarrow.parquet.write_table(table, buffer, use_dictionary=False, column_encoding="BYTE_STREAM_SPLIT",
                                    compression="lz4", write_statistics=False)
    elif file_format == "csv":
        import pyarrow.csv

        pyarrow.csv.write_csv(table, buffer)
    else:
        raise CosimConfigError(f"result format {file_format!r}: expected 'csv' or 'parquet'")
    return buffer.getvalue().to_pybytes()


def write_result(frame: pd.DataFrame | Recording, path: Path | str) -> Path:
    """Write a result as CSV or Parquet, chosen by the suffix of ``path``; return the path."""
    path = Path(path)
    formats = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet"}
    if path.suffix not in formats:
        raise CosimConfigError(f"result file {path}: suffix must be .csv or .parquet")
    data = encode_result(frame, formats[path.suffix])
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_atomically(path, data)  # an interrupted run leaves no half-written result
