"""One FMU loaded for co-simulation, with raw FMI calls bound once for the stepping loop.

fmpy's convenience methods (``getReal([...])``) build ctypes arrays and lists on every call; the
stepping loop instead calls the FMI functions directly with value-reference and value arrays
prepared once, and only checks the returned status. Set-up calls (instantiate, start values,
initialisation) go through fmpy's methods, where their cost does not matter.
"""
from __future__ import annotations

import ctypes
import os
from collections import deque
from collections.abc import Callable, Mapping
from contextlib import contextmanager, suppress
from ctypes import byref, c_double, c_size_t, c_void_p
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from fmpy.fmi1 import FMICallException, printLogMessage
from fmpy.fmi2 import (FMU2Model, FMU2Slave, addLoggerProxy, calloc, fmi2Boolean, fmi2CallbackAllocateMemoryTYPE,
                       fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2True, free)
from fmpy.fmi3 import FMU3Model, FMU3Slave, fmi3Boolean, fmi3Float64
from fmpy.sundials import CVodeSolver

from fmu.archive import open_fmu

from . import native_loop
from .config import Component, Interface
from .errors import FmuCallError, UnknownVariableError, UnsupportedFmuError, VariableKindError

#: Highest FMI status the loop accepts: OK (0) and Warning (1); Discard, Error, Fatal fail.
WARNING_STATUS = 1
STATUS_ERROR = 3
#: The FMU's latest log messages kept for error reports (a long run may log without end).
LOG_MESSAGES_KEPT = 20
#: How many of them an error report quotes: the lines just before a failure give its reason.
LOG_LINES_QUOTED = 5

REAL_TYPES = ("Real", "Float64")
INTEGER_TYPES = ("Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64",
                 "UInt64", "Enumeration")


@dataclass(frozen=True)
class LoopCall:
    """One call of the stepping loop: ``function(*arguments)``, returning an FMI status.

    ``function`` is a raw FMI function (:meth:`FmuInstance.raw_function`) or a Python function
    that makes such calls; its arguments are prepared once, so the loop only calls and compares.
    ``native`` describes the same call (or calls) for the C loop (:mod:`cosim.native_loop`);
    empty when it must run in Python (a PythonFMU, a Model Exchange step through CVode).
    """

    function: Callable[..., int]
    arguments: tuple
    instance: "FmuInstance"
    name: str  # the FMI function, for error messages
    keep_alive: tuple = ()  # arrays the pointer arguments refer into
    native: tuple[native_loop.NativeCall, ...] = ()

    def run(self, time: float) -> None:
        """Make the call once, raising :class:`FmuCallError` on a failing status at ``time`` (s)."""
        self.instance.fail_on_status(self.name, self.function(*self.arguments), time)


_PYTHONFMU_LOADED = False


def pythonfmu_loaded() -> bool:
    """True once a PythonFMU binary was loaded in this process.

    PythonFMU 0.7's library destructor runs after Python has been finalised and can crash the
    exiting process; a command that loaded one ends with ``os._exit`` (see reports.cli).
    """
    return _PYTHONFMU_LOADED


#: Log messages of FMI 2 instances, by the componentEnvironment of their callback structure.
_FMI2_MESSAGES: dict[int, deque] = {}
#: Every FMI 2 callback structure handed out: FMUs keep the pointer they are given (PythonFMU's
#: binaries use it again when the process exits), so none is ever freed. One per instantiation.
_FMI2_CALLBACK_STRUCTURES: list[fmi2CallbackFunctions] = []


def _log_line(category: bytes | str | None, message: bytes) -> str:
    """One FMU log message as quoted in an error report: ``[category] message``."""
    text = message.decode(errors="replace").strip()
    category = category.decode(errors="replace") if isinstance(category, bytes) else category
    return f"[{category}] {text}" if category else text


def _log_fmi2_message(environment, instance_name, status, category, message) -> None:
    messages = _FMI2_MESSAGES.get(environment)
    if messages is not None:
        messages.append(_log_line(category, message))
    else:  # an instance with fmpy's default callbacks (the proxy forwards to us): printed as fmpy does
        printLogMessage(environment, instance_name, status, category, message)


_FMI2_LOGGER = fmi2CallbackLoggerTYPE(_log_fmi2_message)
_FMI2_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(calloc)
_FMI2_FREE = fmi2CallbackFreeMemoryTYPE(free)


def _fmi2_callbacks(messages: deque) -> tuple[fmi2CallbackFunctions, int]:
    """A callback structure whose logger appends to ``messages``, and its environment key.

    The FMU passes the structure's componentEnvironment back with every message, so messages
    reach their own instance even when two instances share an instance name (a worker's pool
    holds "plant" of every plant FMU it ran).
    """
    key = len(_FMI2_CALLBACK_STRUCTURES) + 1
    callbacks = fmi2CallbackFunctions()
    callbacks.logger, callbacks.allocateMemory, callbacks.freeMemory = _FMI2_LOGGER, _FMI2_ALLOCATE, _FMI2_FREE
    callbacks.componentEnvironment = key
    # fmpy's native proxy formats the variadic message; it forwards to the logger of the
    # structure it was last given, so giving it each new structure keeps that logger ours.
    addLoggerProxy(byref(callbacks))
    _FMI2_CALLBACK_STRUCTURES.append(callbacks)
    _FMI2_MESSAGES[key] = messages
    return callbacks, key


def address_of(array: np.ndarray, offset: int = 0) -> c_void_p:
    """Return the address of ``array[offset]`` as a pointer argument; ``array`` must outlive it."""
    return c_void_p(array.ctypes.data + offset * array.itemsize)


def value_references(vrs) -> np.ndarray:
    """Value references as a contiguous ``uint32`` array (FMI 2 and 3 both use 32 bits)."""
    return np.ascontiguousarray(vrs, dtype=np.uint32)


class _NoInput:
    """fmpy's CVode wrapper applies an input object in its root function; inputs are set by the
    master, so there is nothing to apply."""

    @staticmethod
    def apply(time: float) -> None:
        del time


def continuous_state_names(model_description) -> set[str]:
    """Names of an FMU's continuous states: the variables of its ModelStructure derivatives."""
    return {d.variable.derivative.name for d in model_description.derivatives if d.variable.derivative is not None}


class FmuInstance:
    """An FMU instance: model description, fmpy object and the raw calls of the loop.

    Parameters
    ----------
    component : Component
        What to load and how to configure it.
    unzip_directory : Path
        Empty or new folder to extract the FMU into (kept until :meth:`close`).

    Raises
    ------
    FileNotFoundError
        The FMU file does not exist.
    fmu.archive.FmuFileError
        The file is not a usable FMU (a ``ValueError`` naming the file and the problem).
    UnsupportedFmuError
        The FMU lacks the requested interface.
    """

    def __init__(self, component: Component, unzip_directory: Path):
        self._log_messages: deque[str] = deque(maxlen=LOG_MESSAGES_KEPT)
        self.component = component
        self.path = component.path
        # Checked before anything is extracted or loaded: zip, paths, schema, version, binary.
        opened = open_fmu(self.path, unzip_directory)
        self.model_description = opened.model_description
        self.fmi_major = opened.fmi_major
        self.interface = self._choose_interface(component.interface)
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        self._alias_to_name = {alias: name for name, alias in component.aliases.items()}
        for name in component.aliases:
            self.variable(name)  # an alias for a variable that does not exist is a typo
        description = (self.model_description.coSimulation if self.interface is Interface.CO_SIMULATION
                       else self.model_description.modelExchange)
        fmu_class = {(2, Interface.CO_SIMULATION): FMU2Slave, (2, Interface.MODEL_EXCHANGE): FMU2Model,
                     (3, Interface.CO_SIMULATION): FMU3Slave, (3, Interface.MODEL_EXCHANGE): FMU3Model}
        self.fmu = fmu_class[self.fmi_major, self.interface](
            guid=self.model_description.guid,
            unzipDirectory=str(opened.unzip_directory),
            modelIdentifier=description.modelIdentifier,
            instanceName=component.name)
        self._pythonfmu = (self.model_description.generationTool or "").startswith("PythonFMU")
        if self._pythonfmu:
            global _PYTHONFMU_LOADED
            _PYTHONFMU_LOADED = True
            # A PythonFMU binary runs Python code in this interpreter, but ctypes releases the GIL
            # around calls into a CDLL: other threads (a progress bar, a worker pool) then run
            # alongside it, which has crashed the process. A PyDLL handle keeps the GIL held.
            self.fmu.dll = ctypes.PyDLL(self.fmu.dll._name)
            self.fmu._loadFunctions()
        #: Raw ctypes FMI functions by name (argtypes set by fmpy), for loops that bypass fmpy.
        self.functions = self.fmu._functions
        self._prefix = "fmi2" if self.fmi_major == 2 else "fmi3"
        self._solver: CVodeSolver | None = None
        self._instantiated = False
        self._messages_key: int | None = None  # FMI 2: where the logger files this instance's messages
        # Terminate is legal only after a successful initialisation and before any error
        # status; called on a failed PythonFMU instance it has crashed the process.
        self._terminable = False

    # ---------------------------------------------------------------------------------------
    # variables

    def _choose_interface(self, requested: Interface | None) -> Interface:
        md = self.model_description
        available = {Interface.CO_SIMULATION: md.coSimulation is not None,
                     Interface.MODEL_EXCHANGE: md.modelExchange is not None}
        if requested is None:
            return Interface.CO_SIMULATION if available[Interface.CO_SIMULATION] else Interface.MODEL_EXCHANGE
        if not available[requested]:
            raise UnsupportedFmuError(f"{self.path.name} has no {requested.name.replace('_', '-').lower()} interface")
        return requested

    def variable(self, name: str):
        """Return the model variable called ``name`` (FMU name or alias)."""
        resolved = self._alias_to_name.get(name, name)
        try:
            return self.variables[resolved]
        except KeyError:
            known = [*self.variables, *self.component.aliases.values()]
            raise UnknownVariableError(self.path, name, self.component.name, known) from None

    def interface_name(self, variable_name: str) -> str:
        """Name under which ``variable_name`` is matched to other components' variables."""
        return self.component.aliases.get(variable_name, variable_name)

    def real_reference(self, name: str, causality: str | None = None) -> int:
        """Value reference of the real variable ``name``, optionally checking its causality."""
        variable = self.variable(name)
        if variable.type not in REAL_TYPES:
            raise VariableKindError(self.path, name, f"is {variable.type}; only real signals connect")
        if causality is not None and variable.causality != causality:
            raise VariableKindError(self.path, name, f"is {variable.causality}, not {causality}")
        return variable.valueReference

    @cached_property
    def _continuous_states(self) -> set[str]:
        return continuous_state_names(self.model_description)

    def recorded_reference(self, name: str) -> int:
        """Value reference of the real variable ``name`` to record: an output or a continuous
        state (a state need not be an output, and it is what a run's settling is judged on)."""
        return self.real_reference(name, None if self.variable(name).name in self._continuous_states else "output")

    def names_with_causality(self, causality: str) -> list[str]:
        """Names of the real variables with ``causality`` (``"input"`` or ``"output"``)."""
        return [v.name for v in self.model_description.modelVariables
                if v.causality == causality and v.type in REAL_TYPES]

    # ---------------------------------------------------------------------------------------
    # set-up

    def enter_initialisation(self, start_time: float, stop_time: float, relative_tolerance: float) -> None:
        """Instantiate, apply the start values and enter initialisation mode.

        Parameters
        ----------
        start_time, stop_time : float
            Simulation interval in s.
        relative_tolerance : float
            Passed to the FMU and, for Model Exchange, used by the master's CVode integrator.
        """
        with self._named_failures():
            if not self._instantiated:
                self._instantiate()
                self._instantiated = True
            self._apply_start_values(self.component.start_values)
            if self.fmi_major == 2:
                self.fmu.setupExperiment(tolerance=relative_tolerance, startTime=start_time, stopTime=stop_time)
                self.fmu.enterInitializationMode()
            else:
                self.fmu.enterInitializationMode(tolerance=relative_tolerance, startTime=start_time,
                                                 stopTime=stop_time)
        self._start_time, self._relative_tolerance = start_time, relative_tolerance

    def exit_initialisation(self) -> None:
        """Leave initialisation mode; a Model Exchange instance continues into continuous time."""
        with self._named_failures():
            self.fmu.exitInitializationMode()
            if self.interface is Interface.MODEL_EXCHANGE:
                self._handle_event()
                self.fmu.enterContinuousTimeMode()
        if self.interface is Interface.MODEL_EXCHANGE:
            self._solver = self._make_solver(self._start_time, self._relative_tolerance)
        self._terminable = True

    def _instantiate(self) -> None:
        """Instantiate with a logger that keeps the FMU's messages, so that a refusal (a GUID or
        instantiation token that does not match the binary, missing resources) says why."""
        messages = self._log_messages
        try:
            if self.fmi_major == 2:
                callbacks, self._messages_key = _fmi2_callbacks(messages)
                # PythonFMU drops every message, errors included, unless logging is on; other
                # FMUs report errors regardless, and logging on would only add debug chatter.
                self.fmu.instantiate(callbacks=callbacks, loggingOn=self._pythonfmu)
            else:
                self.fmu.instantiate(logMessage=lambda environment, status, category, message: messages.append(
                    _log_line(category, message)))
        except FMICallException:  # a status, not a refusal: _named_failures names it
            raise
        except Exception:  # fmpy raises a bare Exception when the FMU returns no instance
            raise FmuCallError(self.path, f"fmi{self.fmi_major}Instantiate", STATUS_ERROR,
                               detail="the FMU refused to instantiate", log_lines=self.recent_log_lines()) from None

    def recent_log_lines(self) -> tuple[str, ...]:
        """What the FMU logged last (up to :data:`LOG_LINES_QUOTED` lines, a message repeated
        at once kept once): the reason behind a failed call, in its own words."""
        lines: list[str] = []
        for message in self._log_messages:
            if not lines or message != lines[-1]:  # PythonFMU logs a failing call's reason twice
                lines.append(message)
        return tuple(lines[-LOG_LINES_QUOTED:])

    @contextmanager
    def _named_failures(self):
        """Turn fmpy's status exception into an :class:`FmuCallError` naming this FMU."""
        try:
            yield
        except FMICallException as error:
            self._terminable = False
            raise FmuCallError(self.path, error.function, error.status, log_lines=self.recent_log_lines()) from None

    def _apply_start_values(self, values: Mapping[str, float]) -> None:
        fmu, fmi3 = self.fmu, self.fmi_major == 3
        for name, value in values.items():
            variable = self.variable(name)
            vr = [variable.valueReference]
            if variable.type in REAL_TYPES:
                fmu.setFloat64(vr, [float(value)]) if fmi3 else fmu.setReal(vr, [float(value)])
            elif variable.type in INTEGER_TYPES:
                # FMI 3 has one setter per integer type (an enumeration is an Int64); FMI 2 one for all
                setter = (f"set{'Int64' if variable.type == 'Enumeration' else variable.type}" if fmi3
                          else "setInteger")
                getattr(fmu, setter)(vr, [int(value)])
            elif variable.type == "Boolean":
                fmu.setBoolean(vr, [bool(value)])
            else:
                raise VariableKindError(self.path, name, f"is {variable.type}, which cannot be given a start value")

    def _handle_event(self) -> None:
        """Event iteration (after initialisation or when the FMU asks for it): the suite's plants
        have no discrete states, but the FMI state machine still requires the iteration."""
        if self.fmi_major == 2:
            while self.fmu.newDiscreteStates()[0]:
                pass
        else:
            while self.fmu.updateDiscreteStates()[0]:
                pass

    def _make_solver(self, start_time: float, relative_tolerance: float) -> CVodeSolver:
        md = self.model_description
        if md.numberOfEventIndicators:
            raise UnsupportedFmuError(
                f"{self.path.name}: Model Exchange with event indicators is not supported; use Co-Simulation")
        f, c = self.functions, self.fmu.component
        p = self._prefix
        set_time, set_x = f[p + "SetTime"], f[p + "SetContinuousStates"]
        get_x = f[p + "GetContinuousStates"]
        get_dx = f["fmi2GetDerivatives" if self.fmi_major == 2 else "fmi3GetContinuousStateDerivatives"]
        get_nominals = f[p + "GetNominalsOfContinuousStates"]
        return CVodeSolver(
            nx=md.numberOfContinuousStates, nz=0,
            get_x=lambda x, n: get_x(c, x, n), set_x=lambda x, n: set_x(c, x, n),
            get_dx=lambda dx, n: get_dx(c, dx, n), get_z=lambda z, n: None,
            get_nominals=lambda x, n: get_nominals(c, x, n), set_time=lambda t: set_time(c, t),
            input=_NoInput(), startTime=start_time, relativeTolerance=relative_tolerance,
            maxNumSteps=100_000)

    # ---------------------------------------------------------------------------------------
    # raw calls of the loop

    def fail_on_status(self, function: str, status: int, time: float | None = None) -> None:
        """Raise :class:`FmuCallError` when ``status`` from ``function`` is Discard or worse."""
        if status > WARNING_STATUS:
            self._terminable = False
            raise FmuCallError(self.path, function, status, time, log_lines=self.recent_log_lines())

    def raw_function(self, name: str):
        """The FMI function ``name`` without argument types, returning the status as an int.

        ctypes converts every argument of a function with declared argument types on each
        call, which costs as much as the call; the loop passes ready-made ctypes values instead.
        """
        function = self.fmu.dll[name]  # indexing makes a new function object; fmpy's keeps its types
        function.restype = ctypes.c_int
        return function

    def getter(self, vrs: np.ndarray, destination: np.ndarray, offset: int) -> "LoopCall":
        """Call writing the real values of ``vrs`` into ``destination[offset:offset+len(vrs)]``."""
        return self._transfer(self._prefix + ("GetReal" if self.fmi_major == 2 else "GetFloat64"),
                              vrs, destination, offset)

    def setter(self, vrs: np.ndarray, source: np.ndarray, offset: int) -> "LoopCall":
        """Call setting the real variables ``vrs`` from ``source[offset:offset+len(vrs)]``."""
        return self._transfer(self._prefix + ("SetReal" if self.fmi_major == 2 else "SetFloat64"),
                              vrs, source, offset)

    def _transfer(self, name: str, vrs: np.ndarray, values: np.ndarray, offset: int) -> "LoopCall":
        count = c_size_t(len(vrs))
        arguments = (c_void_p(self.fmu.component), address_of(vrs), count, address_of(values, offset))
        if self.fmi_major == 3:
            arguments += (count,)  # nValues: one value per scalar variable
        function = self.raw_function(name)
        native = () if self._pythonfmu else (
            native_loop.transfer_call(self.fmi_major, function, self.fmu.component, vrs, values, offset),)
        return LoopCall(function, arguments, self, name, keep_alive=(vrs, values), native=native)

    def stepper(self, step_size: float, clock: c_double) -> "LoopCall":
        """Call advancing the instance by ``step_size`` (s) from the communication point the
        loop writes into ``clock`` (s) before each step."""
        if self.interface is Interface.MODEL_EXCHANGE:
            return self._model_exchange_stepper(step_size, clock)
        name = self._prefix + "DoStep"
        do_step, component, step = self.raw_function(name), c_void_p(self.fmu.component), c_double(step_size)
        # A PythonFMU runs Python code in its doStep: it needs the GIL, which the C loop does not hold.
        native = () if self._pythonfmu else (
            native_loop.do_step_call(self.fmi_major, do_step, self.fmu.component, step_size),)
        if self.fmi_major == 2:
            return LoopCall(do_step, (component, clock, step, ctypes.c_int(fmi2True)), self, name, native=native)
        # Instantiated without event mode or early return, so only a termination request
        # needs looking at among the flags fmi3DoStep reports.
        event_needed, terminate, early_return = fmi3Boolean(), fmi3Boolean(), fmi3Boolean()
        arguments = (component, clock, step, fmi3Boolean(True), byref(event_needed), byref(terminate),
                     byref(early_return), byref(fmi3Float64()))
        path = self.path

        def step_fmi3() -> int:
            status = do_step(*arguments)
            if terminate.value:
                raise FmuCallError(path, name, status, clock.value, "the FMU asked to terminate",
                                   self.recent_log_lines())
            return status
        return LoopCall(step_fmi3, (), self, name, native=native)

    def _model_exchange_stepper(self, step_size: float, clock: c_double) -> "LoopCall":
        solver, fmu, component = self._solver, self.fmu, self.fmu.component
        set_time = self.functions[self._prefix + "SetTime"]
        completed_name = self._prefix + "CompletedIntegratorStep"
        completed = self.functions[completed_name]
        enter_event, terminate = (fmi2Boolean(), fmi2Boolean()) if self.fmi_major == 2 else (fmi3Boolean(), fmi3Boolean())
        no_prior_state = fmi2True if self.fmi_major == 2 else fmi3Boolean(True)
        handle_event, path = self._handle_event, self.path

        def step() -> int:
            # The inputs jump at every communication point (zero-order hold), so CVode restarts
            # there instead of extrapolating its history across the jump.
            time = clock.value
            next_time = time + step_size
            solver.reset(time)
            try:
                solver.step(time, next_time)
            except RuntimeError as error:  # CVode gave up (error test or convergence failures)
                self._terminable = False
                raise FmuCallError(path, "CVode", STATUS_ERROR, time, str(error), self.recent_log_lines()) from None
            set_time(component, next_time)  # CVode's last RHS call may have been elsewhere
            status = completed(component, no_prior_state, byref(enter_event), byref(terminate))
            self.fail_on_status(completed_name, status, next_time)
            if terminate.value:
                raise FmuCallError(path, completed_name, status, next_time, "the FMU asked to terminate",
                                   self.recent_log_lines())
            if enter_event.value:
                with self._named_failures():
                    fmu.enterEventMode()
                    handle_event()
                    fmu.enterContinuousTimeMode()
            return status
        return LoopCall(step, (), self, completed_name)

    # ---------------------------------------------------------------------------------------

    def finish_run(self) -> None:
        """Terminate the run (when it initialised and never failed); the instance stays loaded."""
        self._solver = None
        if self._terminable:
            self._terminable = False
            # A refusal to terminate must not hide the result or the error of the run.
            with suppress(FMICallException):
                self.fmu.terminate()

    def reuse(self, component: Component) -> bool:
        """Make a finished instance ready for another run with ``component``'s start values.

        Resets the FMU (fmi2Reset / fmi3Reset) instead of loading and instantiating it again.
        ``component`` must differ from the loaded one in its start values only. Returns False
        when the FMU refuses the reset; the instance must then be closed.
        """
        same_file = os.path.abspath(component.path) == os.path.abspath(self.component.path)  # as the pool keys
        if not same_file or component.aliases != self.component.aliases:
            raise ValueError(f"{self.path.name}: an instance is reused only for the same FMU and aliases")
        self.finish_run()
        if self._instantiated:
            try:
                self.fmu.reset()
            except FMICallException:
                return False
        self.component = component
        self._log_messages.clear()
        return True

    def close(self) -> None:
        """Terminate and free the instance (safe to call twice)."""
        if self._instantiated:
            self.finish_run()
            self._instantiated = False
            self.fmu.freeInstance()
        _FMI2_MESSAGES.pop(self._messages_key, None)  # its structure stays, its messages go nowhere

    def start_value(self, name: str) -> float:
        """Value a real variable holds before anything is connected: the configured start value,
        else the model description's, else 0."""
        variable = self.variable(name)
        # configured by the FMU's name or by an alias (a name map's start values may use either)
        configured = [value for key, value in self.component.start_values.items() if self.variable(key) is variable]
        if configured:
            return float(configured[-1])
        return float(variable.start) if variable.start not in (None, "") else 0.0
