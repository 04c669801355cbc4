"""Name maps: small TOML files fitting an FMU with other variable names to the suite.

Example, for a controller FMU measuring ``pos`` and commanding ``force``::

    # FMU variable name = suite interface name
    [aliases.controller]
    pos = "x"
    force = "F"

    # optional: explicit connections replace matching by name
    [[connections]]
    source = "plant.x"
    target = "controller.pos"

    # optional: parameters and start values
    [start_values.controller]
    gain_scale = 1.0
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .config import Connection
from .errors import CosimConfigError

KNOWN_TABLES = {"aliases", "connections", "start_values"}


@dataclass(frozen=True)
class NameMap:
    """Contents of a name map file: per-component aliases and start values, connections."""

    aliases: dict[str, dict[str, str]] = field(default_factory=dict)
    connections: tuple[Connection, ...] = ()
    start_values: dict[str, dict[str, float]] = field(default_factory=dict)


def load_name_map(path: Path | str) -> NameMap:
    """Read a name map TOML file.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    CosimConfigError
        If it is not valid TOML or does not have the documented layout.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise CosimConfigError(f"name map {path}: {error}") from None
    unknown = set(data) - KNOWN_TABLES
    if unknown:
        raise CosimConfigError(f"name map {path}: unknown tables {sorted(unknown)}; known: {sorted(KNOWN_TABLES)}")
    try:
        aliases = {component: {str(k): str(v) for k, v in table.items()}
                   for component, table in data.get("aliases", {}).items()}
        start_values = {component: {str(k): float(v) for k, v in table.items()}
                        for component, table in data.get("start_values", {}).items()}
        connections = tuple(Connection(entry["source"], entry["target"]) for entry in data.get("connections", []))
    except (AttributeError, KeyError, TypeError, ValueError) as error:
        raise CosimConfigError(f"name map {path}: malformed entry ({error})") from None
    return NameMap(aliases, connections, start_values)
