"""Resolve the connections of a system: explicit ones are checked, missing ones found by name."""
from __future__ import annotations

from collections.abc import Mapping

from .config import Connection, SystemConfig, split_signal
from .errors import ConnectionError_
from .instance import FmuInstance


def resolve_connections(system: SystemConfig, instances: Mapping[str, FmuInstance]) -> list[Connection]:
    """Return the system's connections in FMU variable names, each input connected at most once.

    Parameters
    ----------
    system : SystemConfig
        With explicit connections, those are checked and returned; without, every input is
        connected to the single output of another component with the same interface name.
    instances : Mapping[str, FmuInstance]
        Loaded FMUs by component name.

    Raises
    ------
    ConnectionError_
        A connection names an unknown component, joins a component to itself, connects an input
        twice, or (matching by name) an input matches outputs of several components.
    UnknownVariableError
        A connection names a variable the FMU lacks or with the wrong causality.
    """
    if system.connections:
        connections = [_checked(connection, instances) for connection in system.connections]
    else:
        connections = _match_by_name(system, instances)
    targets = [c.target for c in connections]
    doubled = sorted({t for t in targets if targets.count(t) > 1})
    if doubled:
        raise ConnectionError_(f"inputs connected more than once: {doubled}")
    return connections


def _instance(instances: Mapping[str, FmuInstance], component: str, signal: str) -> FmuInstance:
    try:
        return instances[component]
    except KeyError:
        raise ConnectionError_(f"connection signal {signal!r}: no component {component!r}; "
                               f"components: {sorted(instances)}") from None


def _checked(connection: Connection, instances: Mapping[str, FmuInstance]) -> Connection:
    source_component, source_variable = split_signal(connection.source)
    target_component, target_variable = split_signal(connection.target)
    if source_component == target_component:
        raise ConnectionError_(f"connection {connection.source} -> {connection.target} joins a component to itself")
    source = _instance(instances, source_component, connection.source)
    target = _instance(instances, target_component, connection.target)
    source.real_reference(source_variable, "output")
    target.real_reference(target_variable, "input")
    # Aliases are resolved here so that every later stage sees the FMU's own names.
    return Connection(f"{source_component}.{source.variable(source_variable).name}",
                      f"{target_component}.{target.variable(target_variable).name}")


def _match_by_name(system: SystemConfig, instances: Mapping[str, FmuInstance]) -> list[Connection]:
    outputs_by_interface_name: dict[str, list[str]] = {}
    for component in system.components:
        instance = instances[component.name]
        for name in instance.names_with_causality("output"):
            outputs_by_interface_name.setdefault(instance.interface_name(name), []).append(f"{component.name}.{name}")
    connections = []
    for component in system.components:
        instance = instances[component.name]
        for name in instance.names_with_causality("input"):
            candidates = [s for s in outputs_by_interface_name.get(instance.interface_name(name), [])
                          if split_signal(s)[0] != component.name]
            if len(candidates) > 1:
                raise ConnectionError_(
                    f"{instance.path.name}: input {name!r} of {component.name!r} matches several outputs "
                    f"{candidates}; give explicit connections")
            if candidates:
                connections.append(Connection(candidates[0], f"{component.name}.{name}"))
    return connections
