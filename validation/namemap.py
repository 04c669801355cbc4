"""Name maps for the plant checks: the suite's plant names and units, and loading a map
(:mod:`cosim.name_map`, the one format for every stage) that may map only those.

Example, for a model exported by OpenModelica from a package that names the angles
``pendulum.phi1`` and ``pendulum.phi2``::

    # suite name = "FMU variable name"
    [variables]
    theta1 = "pendulum.phi1"
    theta2 = "pendulum.phi2"

    [parameters]   # optional
    m1 = "cart.m"
"""
from __future__ import annotations

from pathlib import Path

from cosim.name_map import NameMap, load_name_map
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


def load_plant_name_map(path: Path | str) -> NameMap:
    """Read and check the name map of a plant FMU: ``[variables]`` may map the suite's
    variables (:data:`VARIABLE_UNITS`), ``[parameters]`` its parameters.

    Raises
    ------
    cosim.name_map.NameMapError
        Listing every problem of the file (see :func:`cosim.name_map.load_name_map`).
    """
    return load_name_map(path, KNOWN_NAMES)
