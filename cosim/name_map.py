"""Name maps: one small TOML file fitting an FMU whose variables have other names to the suite.

The same file serves co-simulation (``dipc simulate --controller-map`` / ``--plant-map``) and
the plant checks (``dipc validate --name-map``, campaigns, ``dipc equiv``). Each key is a suite
name, each value the FMU's name for it; names not listed are looked up unchanged. Example, for
a controller FMU written in C that measures ``pos`` and commands ``force``::

    # suite name = "FMU variable name"
    [variables]
    x = "pos"
    F = "force"

    [parameters]      # optional: plant parameters (m1, ..., g) under other names
    m1 = "cart.m"

    [start_values]    # optional: values set before initialisation, by either name
    k_pos = 10.0

Only names are mapped; the FMU must use the suite's units and sign conventions (SI units, angles
from the vertical, theta2 relative to link 1). :func:`load_name_map` checks the whole file and
reports every problem at once, each with the file and the key.
"""
from __future__ import annotations

import math
import tomllib
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from fmu.files import ProblemsError

NAME_TABLES = ("variables", "parameters")
TABLES = (*NAME_TABLES, "start_values")


class NameMapError(ProblemsError):
    """A name map file cannot be used; :attr:`problems` lists every problem found."""

    def __init__(self, path: Path | str, problems: list[str]):
        self.path = Path(path)
        super().__init__(f"name map {self.path}", problems)


@dataclass(frozen=True)
class NameMap:
    """Suite name -> FMU name, for variables and parameters; unlisted names map to themselves.

    Parameters
    ----------
    variables : mapping of str to str
        States, inputs and outputs.
    parameters : mapping of str to str
        Parameters.
    start_values : mapping of str to float
        Values (SI units) to set before initialisation, keyed by suite or FMU name.
    source : str
        File the map was read from (empty for a map built in code).
    """

    variables: Mapping[str, str] = field(default_factory=dict)
    parameters: Mapping[str, str] = field(default_factory=dict)
    start_values: Mapping[str, float] = field(default_factory=dict)
    source: str = ""

    def fmu_name(self, suite_name: str) -> str:
        """The FMU's name of a suite variable or parameter."""
        return self.variables.get(suite_name) or self.parameters.get(suite_name) or suite_name

    def suite_name(self, fmu_name: str) -> str:
        """The suite's name of an FMU variable (the inverse of :meth:`fmu_name`)."""
        return self.aliases.get(fmu_name, fmu_name)

    @property
    def aliases(self) -> dict[str, str]:
        """FMU name -> suite name of every mapped name (the form ``cosim.config.Component``
        takes: the master matches and records the FMU's variables under the suite names)."""
        return {fmu: suite for table in (self.variables, self.parameters) for suite, fmu in table.items()}

    def fmu_start_values(self) -> dict[str, float]:
        """The start values keyed by the FMU's names."""
        return {self.fmu_name(name): value for name, value in self.start_values.items()}


def load_name_map(path: Path | str, known: Mapping[str, Collection[str]] | None = None) -> NameMap:
    """Read and check a name map file.

    Parameters
    ----------
    path : path
        TOML file with the tables ``[variables]``, ``[parameters]`` and ``[start_values]``, each
        optional.
    known : mapping of table name to suite names, optional
        The suite names each of ``variables`` and ``parameters`` may map (the plant checks know
        theirs); None accepts any name.

    Returns
    -------
    NameMap

    Raises
    ------
    NameMapError
        If the file is missing or not TOML, or listing every unknown table or key, every name
        that is not a non-empty string, every start value that is not a finite number and every
        FMU name claimed by two suite names.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as error:
        raise NameMapError(path, [f"cannot read the file: {error.strerror}"]) from None
    except tomllib.TOMLDecodeError as error:
        raise NameMapError(path, [f"not valid TOML: {error}"]) from None
    except UnicodeDecodeError as error:
        raise NameMapError(path, [f"not UTF-8 text: {error.reason} at byte {error.start}"]) from None

    problems = [f"unknown table or key [{key}] (known tables: {', '.join(f'[{t}]' for t in TABLES)})"
                for key in data if key not in TABLES]
    tables = {name: _table(data, name, problems) for name in TABLES}
    names = {name: _names(tables[name], name, known, problems) for name in NAME_TABLES}
    start_values = {}
    for key, value in tables["start_values"].items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            problems.append(f"start_values.{key}: expected a finite number, got {value!r}")
        else:
            start_values[key] = float(value)
    claimed: dict[str, str] = {}
    for table_name, table in names.items():
        for key, target in table.items():
            if target in claimed:
                problems.append(f"{table_name}.{key}: FMU name {target!r} is already mapped by {claimed[target]}")
            else:
                claimed[target] = f"{table_name}.{key}"
    if problems:
        raise NameMapError(path, problems)
    return NameMap(names["variables"], names["parameters"], start_values, str(path))


def _table(data: dict, name: str, problems: list[str]) -> dict:
    table = data.get(name, {})
    if not isinstance(table, dict):
        problems.append(f"[{name}] must be a table, got {type(table).__name__}")
        return {}
    return table


def _names(table: dict, table_name: str, known: Mapping[str, Collection[str]] | None,
            problems: list[str]) -> dict[str, str]:
    """The valid ``suite name = "FMU name"`` entries of one table; problems for the others."""
    allowed = known.get(table_name) if known is not None else None
    names = {}
    for key, value in table.items():
        where = f"{table_name}.{key}"
        if allowed is not None and key not in allowed:
            other = next((t for t, keys in known.items() if key in keys), None)
            hint = f"it belongs in [{other}]" if other else f"known: {', '.join(allowed)}"
            problems.append(f"{where}: unknown suite name ({hint})")
        elif not isinstance(value, str) or not value.strip():
            problems.append(f"{where}: the FMU name must be a non-empty string, got {value!r}")
        else:
            names[key] = value
    return names
