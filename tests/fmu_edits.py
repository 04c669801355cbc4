"""Copies of an FMU with edited contents, for the tests of what the suite does with bad FMUs."""
from __future__ import annotations

import re
import zipfile
from collections.abc import Callable, Iterable
from pathlib import Path


def rewritten_fmu(source: Path, target: Path, transform: Callable[[str, bytes], Iterable[tuple[str, bytes]]]) -> Path:
    """Copy the FMU ``source`` to ``target``, passing each entry (name, bytes) through ``transform``,
    which returns the entries to write in its place (none, itself, changed, or more)."""
    with zipfile.ZipFile(source) as original, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as copy:
        for name in original.namelist():
            for new_name, data in transform(name, original.read(name)):
                copy.writestr(new_name, data)
    return target


def with_model_description(source: Path, target: Path, edit: Callable[[str], str]) -> Path:
    """Copy the FMU ``source`` to ``target`` with its modelDescription.xml passed through ``edit``."""
    return rewritten_fmu(source, target, lambda name, data: [
        (name, edit(data.decode()).encode() if name == "modelDescription.xml" else data)])


#: Suite name -> the name a renamed copy of the plant FMU uses (see :func:`renamed_fmu`).
RENAMED = {"theta1": "pendulum.phi1", "theta2": "pendulum.phi2", "omega1": "pendulum.w1", "F": "cart.f",
           "m1": "cart.m", "totalEnergy": "energy.total"}


def renamed_fmu(source: Path, target: Path) -> Path:
    """The FMU with other variable names and a model name that names no configuration."""
    def rename(text):
        for suite_name, fmu_name in RENAMED.items():
            text = text.replace(f'name="{suite_name}"', f'name="{fmu_name}"')
        return re.sub(r'modelName="[^"]*"', 'modelName="Plant"', text)

    return with_model_description(source, target, rename)
