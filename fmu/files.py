"""File helpers shared by every stage: atomic writes, content hashes, and the error of a file
the user wrote (campaign, name map) listing every problem at once.

An interrupted command (Ctrl-C, a killed worker) must never leave a half-written result: every
file the suite writes goes to a temporary file in the same folder first and is renamed over the
target, which POSIX makes atomic.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

#: Mode of written files: readable by all, as files made with open() under the usual umask.
FILE_MODE = 0o644


def write_atomically(path: str | Path, data: bytes | str) -> Path:
    """Write ``data`` (text is UTF-8 encoded) to ``path`` via a temporary file and a rename."""
    path = Path(path)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    descriptor, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(descriptor, FILE_MODE)
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(payload)
        os.replace(temporary, path)
    except BaseException:
        os.unlink(temporary)
        raise
    return path


def sha256_of(path: str | Path) -> str:
    """SHA-256 of a file's content, hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


class ProblemsError(ValueError):
    """A file the user wrote cannot be used; :attr:`problems` lists every problem found, each
    with its location.

    Parameters
    ----------
    subject : str
        What could not be used, e.g. ``"name map maps/om.toml"``.
    problems : list of str
        One line per problem.
    """

    def __init__(self, subject: str, problems: list[str]):
        self.problems = list(problems)
        super().__init__(f"{subject}: {len(self.problems)} problem(s):\n"
                         + "\n".join(f"  - {problem}" for problem in self.problems))


def write_figures(folder: str | Path, name: str, figures: dict, table: str) -> None:
    """Write a benchmark's ``figures`` to ``folder/NAME.json`` and its ``table`` (text) to
    ``folder/NAME.txt``, and print the table."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_atomically(folder / f"{name}.json", json.dumps(figures, indent=1))
    write_atomically(folder / f"{name}.txt", table + "\n")
    print(table)
