"""Which classes a folder of Modelica files defines, where, and their ``experiment`` annotation.

rumoca flattens a named model but does not list a package's models nor hand out annotations; a
build needs both (which models to build, the FMU's DefaultExperiment, its description). This
scan reads only class headers (``partial model Name "description"``), their ``end Name;``, the
file's ``within`` clause and the numbers of an ``experiment(...)`` annotation — comments and
strings are skipped so that a word inside them never counts. Everything else about the source
is rumoca's to read.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from .frontend import Experiment

_CLASS_KINDS = ("model", "block", "class", "package", "connector", "record", "function", "type")
_TOKENS = re.compile(
    r'(?P<comment>//[^\n]*|/\*.*?\*/)|(?P<string>"(?:[^"\\]|\\.)*")|(?P<word>[A-Za-z_][A-Za-z_0-9.]*)|(?P<other>[;=(])',
    re.S)
_EXPERIMENT = re.compile(r"\bexperiment\s*\(([^()]*)\)")
_SETTING = re.compile(r"(StartTime|StopTime|Tolerance|Interval)\s*=\s*([-+0-9.eE]+)")


@dataclass(frozen=True)
class ClassEntry:
    """A class of the source: qualified name, kind, and where its text is."""

    name: str
    kind: str
    partial: bool
    path: Path
    start: int
    end: int
    description: str

    def text(self) -> str:
        return self.path.read_text(errors="replace")[self.start:self.end]

    def experiment(self) -> Experiment | None:
        """The class's own ``experiment`` annotation (not one of a nested class), or None."""
        text = self.text()
        match = None
        for candidate in _EXPERIMENT.finditer(text):
            match = candidate  # the class's annotation comes last, after its nested classes
        if match is None:
            return None
        settings = {key: float(value) for key, value in _SETTING.findall(match.group(1))}
        return Experiment(start_time=settings.get("StartTime", 0.0), stop_time=settings.get("StopTime", 1.0),
                          tolerance=settings.get("Tolerance", 1e-6), interval=settings.get("Interval"))


def scan_file(path: Path) -> list[ClassEntry]:
    """The classes ``path`` defines, nested ones included, with qualified names."""
    text = path.read_text(errors="replace")
    tokens = [(m.lastgroup, m.group(), m.start(), m.end()) for m in _TOKENS.finditer(text)
              if m.lastgroup not in ("comment",)]
    within = ""
    entries: list[ClassEntry] = []
    stack: list[tuple[str, str, bool, int, str]] = []  # name, kind, partial, start, description
    i = 0
    while i < len(tokens):
        kind, value, start, end = tokens[i]
        if kind == "word" and value == "within" and not stack:
            j = i + 1
            within = tokens[j][1] if j < len(tokens) and tokens[j][0] == "word" else ""
            within = "" if within == ";" else within
            i = j + 1
            continue
        if kind == "word" and value == "end" and i + 1 < len(tokens) and tokens[i + 1][0] == "word" and stack \
                and tokens[i + 1][1] == stack[-1][0]:
            name, class_kind, partial, class_start, description = stack.pop()
            prefix = ".".join([within] + [s[0] for s in stack]) if within or stack else ""
            qualified = f"{prefix}.{name}" if prefix else name
            entries.append(ClassEntry(qualified.strip("."), class_kind, partial, path, class_start,
                                      tokens[i + 1][3], description))
            i += 2
            continue
        if kind == "word" and value in _CLASS_KINDS:
            previous = tokens[i - 1][1] if i else ""
            if previous == "end" or (i + 1 >= len(tokens)) or tokens[i + 1][0] != "word":
                i += 1
                continue
            name = tokens[i + 1][1]
            following = tokens[i + 2] if i + 2 < len(tokens) else None
            if following and following[1] == "=":
                i += 2  # a short class definition (type T = Real …): no end
                continue
            if previous in ("extends",) or "." in name:
                i += 1
                continue
            partial = any(tokens[k][1] == "partial" for k in range(max(0, i - 3), i))
            description = following[1][1:-1] if following and following[0] == "string" else ""
            stack.append((name, value, partial, start, description))
            i += 2
            continue
        i += 1
    return entries


def scan_folder(folder: Path) -> list[ClassEntry]:
    """Every class the ``.mo`` files under ``folder`` define, in file order (package.mo first)."""
    files = sorted(folder.rglob("*.mo"), key=lambda p: (p.parent.parts, p.name != "package.mo", p.name))
    return [entry for path in files for entry in scan_file(path)]
