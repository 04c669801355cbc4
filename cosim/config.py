"""Typed configuration of a co-simulation: which FMUs, how they connect, and how to run them.

A :class:`SystemConfig` says *what* is simulated (components and connections) and a
:class:`Scenario` says *how* (time grid, coupling order and the disturbances, noise, saturation
and delay applied to connected signals). Signals are named ``"<component>.<variable>"``, e.g.
``"plant.theta1"`` or ``"controller.F"``.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from types import MappingProxyType

from .errors import CosimConfigError


class Interface(str, Enum):
    """FMI interface type the master drives a component through."""

    CO_SIMULATION = "cs"
    MODEL_EXCHANGE = "me"  # the master integrates the FMU between communication points


class CouplingOrder(str, Enum):
    """Order in which components are stepped within one communication step."""

    GAUSS_SEIDEL = "gauss-seidel"  # in the listed order, each using its predecessors' new outputs
    JACOBI = "jacobi"  # all at once, each using the outputs of the previous communication point


class DisturbanceKind(str, Enum):
    """Shape of an additive input disturbance."""

    STEP = "step"  # adds ``magnitude`` (input units) from ``time`` on
    IMPULSE = "impulse"  # adds ``magnitude / step_size`` over one step: integral ``magnitude``


def split_signal(signal: str) -> tuple[str, str]:
    """Split ``"component.variable"`` at the first dot (variable names may contain dots).

    Raises
    ------
    CosimConfigError
        If ``signal`` has no component part.
    """
    component, dot, variable = signal.partition(".")
    if not dot or not component or not variable:
        raise CosimConfigError(f"signal {signal!r} is not of the form 'component.variable'")
    return component, variable


def _frozen(mapping: Mapping) -> Mapping:
    return MappingProxyType(dict(mapping))


@dataclass(frozen=True)
class Component:
    """One FMU instance in the system.

    Parameters
    ----------
    name : str
        Instance name, unique in the system (``"plant"``, ``"controller"``); signals are
        ``"<name>.<variable>"``.
    path : Path
        The ``.fmu`` file (FMI 2.0 or 3.0).
    interface : Interface or None
        Co-Simulation or Model Exchange; None picks Co-Simulation when the FMU has it.
    start_values : Mapping[str, float]
        Parameters, start values of states and constant inputs, set before initialisation, in the
        FMU's units (SI for the suite's FMUs).
    aliases : Mapping[str, str]
        FMU variable name -> interface name used when connecting by matching names, so an FMU
        with other names (``pos`` for ``x``) fits the suite's interface.
    """

    name: str
    path: Path
    interface: Interface | None = None
    start_values: Mapping[str, float] = field(default_factory=dict)
    aliases: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.name or "." in self.name:
            raise CosimConfigError(f"component name {self.name!r} must be non-empty without '.'")
        object.__setattr__(self, "path", Path(self.path))
        if self.interface is not None:
            object.__setattr__(self, "interface", Interface(self.interface))
        object.__setattr__(self, "start_values", _frozen(self.start_values))
        object.__setattr__(self, "aliases", _frozen(self.aliases))


@dataclass(frozen=True)
class Connection:
    """A directed connection from an output signal to an input signal."""

    source: str  # "plant.x"
    target: str  # "controller.x"

    def __post_init__(self) -> None:
        split_signal(self.source)
        split_signal(self.target)


@dataclass(frozen=True)
class SystemConfig:
    """Components and their connections.

    Parameters
    ----------
    components : tuple[Component, ...]
        The FMU instances; under Gauss–Seidel coupling they are stepped in this order, so list
        the controller before the plant for a controller that acts on the current measurement.
    connections : tuple[Connection, ...]
        Explicit connections. When empty, every input is connected to the one output of another
        component with the same interface name (see :attr:`Component.aliases`); inputs with no
        match keep their start value.
    """

    components: tuple[Component, ...]
    connections: tuple[Connection, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "components", tuple(self.components))
        object.__setattr__(self, "connections", tuple(self.connections))
        names = [c.name for c in self.components]
        if len(set(names)) != len(names):
            raise CosimConfigError(f"component names must be unique, got {names}")
        if not names:
            raise CosimConfigError("a system needs at least one component")

    def component(self, name: str) -> Component:
        """Return the component called ``name``."""
        for component in self.components:
            if component.name == name:
                return component
        raise CosimConfigError(f"no component {name!r}; components: {[c.name for c in self.components]}")


@dataclass(frozen=True)
class Disturbance:
    """An additive disturbance on an input signal (connected or not), e.g. ``"plant.F"``.

    ``magnitude`` is in the input's unit (N for F) for a step, and in the input's unit times
    seconds (N·s for F) for an impulse.
    """

    target: str
    time: float  # s
    magnitude: float
    kind: DisturbanceKind = DisturbanceKind.STEP

    def __post_init__(self) -> None:
        split_signal(self.target)
        object.__setattr__(self, "kind", DisturbanceKind(self.kind))


@dataclass(frozen=True)
class SensorNoise:
    """Seeded Gaussian noise added to measured signals wherever they feed an input.

    Parameters
    ----------
    standard_deviations : Mapping[str, float]
        Source signal -> standard deviation in its unit, e.g. ``{"plant.theta1": 1e-3}`` (rad).
    seed : int
        Seed of the generator: the same seed gives the same noise sequence.
    """

    standard_deviations: Mapping[str, float]
    seed: int = 0

    def __post_init__(self) -> None:
        for signal, std in self.standard_deviations.items():
            split_signal(signal)
            if std < 0:
                raise CosimConfigError(f"noise standard deviation of {signal} is negative: {std}")
        object.__setattr__(self, "standard_deviations", _frozen(self.standard_deviations))


@dataclass(frozen=True)
class Saturation:
    """Limits on an input signal, e.g. the actuator force ``"plant.F"`` within ±20 N."""

    target: str
    lower: float
    upper: float

    def __post_init__(self) -> None:
        split_signal(self.target)
        if not self.lower <= self.upper:
            raise CosimConfigError(f"saturation of {self.target}: lower {self.lower} > upper {self.upper}")


@dataclass(frozen=True)
class Scenario:
    """How to run a system.

    Parameters
    ----------
    stop_time, step_size, start_time : float
        Time grid in s; the communication step is fixed.
    order : CouplingOrder
        Gauss–Seidel (in the listed order) or Jacobi.
    disturbances, saturations : tuple
        Applied to input signals; order of application: connected value, one-step delay, noise
        (on the measured signal), disturbance, saturation (the actuator limits the total).
    noise : SensorNoise or None
        Seeded measurement noise.
    delayed_inputs : tuple[str, ...]
        Input signals that receive their connected value one communication step late.
    extra_outputs : tuple[str, ...]
        Output signals recorded besides the connected ones, e.g. ``"plant.totalEnergy"``.
    relative_tolerance : float
        Relative tolerance of the integrator of Model Exchange components.
    """

    stop_time: float = 10.0
    step_size: float = 1e-3
    start_time: float = 0.0
    order: CouplingOrder = CouplingOrder.GAUSS_SEIDEL
    disturbances: tuple[Disturbance, ...] = ()
    noise: SensorNoise | None = None
    saturations: tuple[Saturation, ...] = ()
    delayed_inputs: tuple[str, ...] = ()
    extra_outputs: tuple[str, ...] = ()
    relative_tolerance: float = 1e-8

    def __post_init__(self) -> None:
        object.__setattr__(self, "order", CouplingOrder(self.order))
        for name in ("disturbances", "saturations", "delayed_inputs", "extra_outputs"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        if not self.step_size > 0:
            raise CosimConfigError(f"step size must be positive, got {self.step_size}")
        if not self.stop_time > self.start_time:
            raise CosimConfigError(f"stop time {self.stop_time} is not after start time {self.start_time}")
        duration = self.stop_time - self.start_time
        if abs(self.step_count * self.step_size - duration) > 1e-9 * max(1.0, duration):
            raise CosimConfigError(f"the simulated time {duration} s is not a whole number of steps of "
                                   f"{self.step_size} s")

    @property
    def step_count(self) -> int:
        """Number of communication steps; the last one ends at the stop time."""
        return int(round((self.stop_time - self.start_time) / self.step_size))
