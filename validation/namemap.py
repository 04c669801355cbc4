"""Name maps: check an FMU whose variables have other names than the suite's.

A name map is a small TOML file; each key is a suite name, each value the FMU's name for it.
Names not listed are looked up unchanged. Example, for a model exported by OpenModelica from a
package that names the angles ``pendulum.phi1`` and ``pendulum.phi2``::

    # suite name = "FMU variable name"
    [variables]
    theta1 = "pendulum.phi1"
    theta2 = "pendulum.phi2"

    [parameters]   # optional
    m1 = "cart.m"

Only names are mapped; the FMU must use the suite's units and sign conventions (SI units, angles
from the vertical, theta2 relative to link 1). :func:`load_name_map` checks the whole file and
reports every problem at once, each with the file and the key.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

from validation.file_errors import ProblemsError
from validation.truth import INPUT_NAMES, PARAMETER_NAMES, POSITION_NAMES, STATE_NAMES

ENERGY_NAMES = ("kineticEnergy", "potentialEnergy", "totalEnergy")
#: The suite's variables and their SI units: everything an FMU check reads or sets.
VARIABLE_UNITS: dict[str, str] = {
    **dict(zip(STATE_NAMES, ("m", "rad", "rad", "m/s", "rad/s", "rad/s"))),
    **dict(zip(INPUT_NAMES, ("N", "N m", "N m"))),
    **{name: "m" for name in POSITION_NAMES},
    **{name: "J" for name in ENERGY_NAMES},
}
KNOWN_NAMES = {"variables": tuple(VARIABLE_UNITS), "parameters": PARAMETER_NAMES}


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
        States, inputs and outputs (keys from :data:`VARIABLE_UNITS`).
    parameters : mapping of str to str
        Plant parameters (keys from :data:`~validation.truth.PARAMETER_NAMES`).
    source : str
        File the map was read from (empty for a map built in code).
    """

    variables: Mapping[str, str] = field(default_factory=dict)
    parameters: Mapping[str, str] = field(default_factory=dict)
    source: str = ""

    def fmu_name(self, suite_name: str) -> str:
        """The FMU's name of a suite variable or parameter."""
        return self.variables.get(suite_name) or self.parameters.get(suite_name) or suite_name

    def suite_name(self, fmu_name: str) -> str:
        """The suite's name of an FMU variable (the inverse of :meth:`fmu_name`)."""
        inverse = {target: key for table in (self.variables, self.parameters) for key, target in table.items()}
        return inverse.get(fmu_name, fmu_name)


def load_name_map(path: Path | str) -> NameMap:
    """Read and check a name map file.

    Parameters
    ----------
    path : path
        TOML file with the tables ``[variables]`` and, optionally, ``[parameters]``.

    Returns
    -------
    NameMap

    Raises
    ------
    NameMapError
        If the file is missing or not TOML, or listing every unknown table or key, every value
        that is not a non-empty string and every FMU name claimed by two suite names.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as error:
        raise NameMapError(path, [f"cannot read the file: {error.strerror}"]) from None
    except tomllib.TOMLDecodeError as error:
        raise NameMapError(path, [f"not valid TOML: {error}"]) from None

    problems = [f"unknown table or key [{key}] (known tables: [variables], [parameters])"
                for key in data if key not in KNOWN_NAMES]
    tables: dict[str, dict[str, str]] = {}
    for table_name, known in KNOWN_NAMES.items():
        table = data.get(table_name, {})
        if not isinstance(table, dict):
            problems.append(f"[{table_name}] must be a table of name = \"FMU name\", got {type(table).__name__}")
            continue
        tables[table_name] = {}
        for key, value in table.items():
            where = f"{table_name}.{key}"
            if key not in known:
                other = next((t for t, names in KNOWN_NAMES.items() if key in names), None)
                hint = f"it belongs in [{other}]" if other else f"known: {', '.join(known)}"
                problems.append(f"{where}: unknown suite name ({hint})")
            elif not isinstance(value, str) or not value.strip():
                problems.append(f"{where}: the FMU name must be a non-empty string, got {value!r}")
            else:
                tables[table_name][key] = value
    claimed: dict[str, str] = {}
    for table_name, table in tables.items():
        for key, target in table.items():
            if target in claimed:
                problems.append(f"{table_name}.{key}: FMU name {target!r} is already mapped by {claimed[target]}")
            else:
                claimed[target] = f"{table_name}.{key}"
    if problems:
        raise NameMapError(path, problems)
    return NameMap(tables.get("variables", {}), tables.get("parameters", {}), str(path))
