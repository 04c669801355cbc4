"""Errors of the Modelica -> FMU stage, each naming what was wrong and where."""
from __future__ import annotations


def describe_equations(rows, equation_texts) -> str:
    """Name residual equations in a message: ``#3 [x - y = 0]; #5 [...]``.

    Parameters
    ----------
    rows : iterable of int
        Zero-based indices of the equations (shown one-based).
    equation_texts : sequence of str
        The text of each residual, by index.
    """
    return "; ".join(f"#{r + 1} [{equation_texts[r]} = 0]" for r in rows)


class ModelicaSyntaxError(ValueError):
    """A Modelica file does not parse; carries the file and line."""

    def __init__(self, path: str, line: int | None, reason: str):
        self.path = path
        self.line = line
        self.reason = reason
        where = f"{path}:{line}" if line is not None else path
        super().__init__(f"{where}: Modelica syntax error: {reason}")


class ModelNotFoundError(LookupError):
    """The requested model is not in the Modelica package."""


class UnsupportedModelError(ValueError):
    """The model parses but the pipeline cannot turn it into an ODE (unbalanced, singular, nonlinear loop)."""


class CompilerNotFoundError(RuntimeError):
    """No C compiler is available to build the FMU binary."""


class CompilationError(RuntimeError):
    """The C compiler rejected the generated code; carries the compiler's output."""


class MissingLibraryError(LookupError):
    """The model uses a package that no given folder or library defines."""
