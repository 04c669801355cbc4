"""A pool of loaded FMU instances, reused between co-simulations through fmi2Reset / fmi3Reset.

Loading an FMU (extracting it, loading its library, instantiating; for a PythonFMU controller
also importing its Python modules) costs a good part of a short run. A campaign worker that
runs many scenarios on the same FMUs keeps them in a pool: a finished instance is reset and
handed out again with the next scenario's start values, where the FMU allows the reset.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .config import Component
from .instance import FmuInstance


def _key(component: Component) -> tuple:
    # The absolute path, not the resolved one: resolving walks every folder of the path (a
    # quarter of a millisecond per scenario); two links to one FMU only load it twice.
    return (os.path.abspath(component.path), component.interface, component.name,
            tuple(sorted(component.aliases.items())))


class InstancePool:
    """Loaded FMU instances by FMU, interface, component name and aliases; see the module docstring."""

    def __init__(self):
        self._folder = tempfile.TemporaryDirectory(prefix="dipc-pool-")
        self._idle: dict[tuple, FmuInstance] = {}
        self._loaded = 0
        self.reused = 0

    def acquire(self, component: Component) -> FmuInstance:
        """An instance for ``component``: an idle one reset for it, or a newly loaded one."""
        instance = self._idle.pop(_key(component), None)
        if instance is not None:
            if instance.reuse(component):
                self.reused += 1
                return instance
            instance.close()
        self._loaded += 1
        return FmuInstance(component, Path(self._folder.name) / f"{self._loaded}-{component.name}")

    def release(self, instance: FmuInstance, healthy: bool) -> None:
        """Return ``instance`` after a run; one whose run failed is freed, not kept."""
        key = _key(instance.component)
        if healthy and key not in self._idle:
            instance.finish_run()
            self._idle[key] = instance
        else:
            instance.close()

    def close(self) -> None:
        """Free every idle instance and delete the extracted files."""
        for instance in self._idle.values():
            instance.close()
        self._idle.clear()
        self._folder.cleanup()
