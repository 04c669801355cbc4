"""Errors raised by the co-simulation stage.

Each error subclasses the built-in exception a caller would naturally catch (``ValueError`` for
bad configuration, ``RuntimeError`` for a failing FMU call, ``FileNotFoundError`` for a missing
file) and names the FMU file and, where there is one, the variable.
"""
from __future__ import annotations

import difflib
from collections.abc import Iterable
from pathlib import Path


class CosimConfigError(ValueError):
    """A system or scenario configuration that cannot be simulated."""


class VariableError(CosimConfigError):
    """A configuration names a variable of an FMU that cannot be used as asked."""

    def __init__(self, fmu_path: Path | str, variable: str, problem: str):
        self.fmu_path = Path(fmu_path)
        self.variable = variable
        super().__init__(f"{self.fmu_path.name}: variable {variable!r} {problem}")


class UnknownVariableError(VariableError, KeyError):
    """A name refers to a variable the FMU does not have; ``known`` names the FMU's variables,
    of which the closest few are suggested."""

    def __init__(self, fmu_path: Path | str, variable: str, component: str, known: Iterable[str] = ()):
        close = difflib.get_close_matches(variable, list(known), n=3)
        hint = f"; did you mean {', '.join(repr(name) for name in close)}?" if close else ""
        super().__init__(fmu_path, variable, f"does not exist (component {component!r}){hint}")

    def __str__(self) -> str:  # KeyError would otherwise quote the whole message
        return str(self.args[0])


class VariableKindError(VariableError):
    """A variable exists but has the wrong type or causality for its use (e.g. an output
    connected as an input)."""


class ConnectionError_(CosimConfigError):
    """A connection between two FMUs is impossible or ambiguous (trailing ``_``: the built-in
    ``ConnectionError`` is about sockets)."""


class UnsupportedFmuError(CosimConfigError):
    """The FMU's FMI version or interface type is not one the master can drive."""


class FmuCallError(RuntimeError):
    """An FMI function returned error or fatal status.

    ``log_lines`` are the FMU's own latest log messages (its reason, in its words), shown
    indented below the call that failed; ``detail`` is what the master adds.
    """

    def __init__(self, fmu_path: Path | str, function: str, status: int, time: float | None = None,
                 detail: str = "", log_lines: Iterable[str] = ()):
        self.fmu_path = Path(fmu_path)
        self.function = function
        self.status = status
        self.time = time
        self.log_lines = tuple(log_lines)
        at = "" if time is None else f" at t = {time:.6g} s"
        log = ("; the FMU logged:" + "".join(f"\n    {line}" for line in self.log_lines) if self.log_lines
               else "; the FMU logged no reason")
        super().__init__(f"{self.fmu_path.name}: {function} returned status {status}{at}"
                         + (f": {detail}" if detail else "") + log)


class ControllerBuildError(RuntimeError):
    """A controller FMU could not be built from its Python source."""


class DivergenceError(RuntimeError):
    """A recorded signal became NaN or infinite: the run diverged (or an FMU misbehaved)."""

    def __init__(self, time: float, signals: list[str]):
        self.time = time
        self.signals = signals
        super().__init__(f"the simulation diverged at t = {time:.6g} s: {', '.join(signals)} "
                         "became NaN or infinite")
