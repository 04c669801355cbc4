"""A Modelica file written by a test: the small, often broken models of the compiler tests."""
from __future__ import annotations

from pathlib import Path

#: The file name every such model is written to.
MODEL_FILE = "Broken.mo"


def write_model(folder: Path, text: str) -> Path:
    """Write ``text`` to ``folder/Broken.mo`` (making ``folder``) and return ``folder``, the package
    folder the compiler reads."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / MODEL_FILE).write_text(text)
    return folder
