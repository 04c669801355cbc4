"""Modelica front end: parse a package folder with pymoca and describe its models.

pymoca does the parsing, flattening and CasADi translation; this module adds what the FMU needs
around it: file-and-line syntax errors, the list of buildable (non-partial) models, declaration
descriptions and units, and the ``experiment`` annotation.
"""
from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

import pymoca.ast
import pymoca.parser
import pymoca.tree

from .errors import ModelicaSyntaxError, ModelNotFoundError

_LINE_IN_MESSAGE = re.compile(r"\(input, line (\d+)\)")


@dataclass(frozen=True)
class Experiment:
    """Default experiment of a model (``experiment`` annotation); times in s."""

    start_time: float = 0.0
    stop_time: float = 1.0
    tolerance: float = 1e-6
    interval: float | None = None


@dataclass(frozen=True)
class ModelicaPackage:
    """A parsed folder of Modelica files."""

    folder: Path
    files: tuple[Path, ...]
    tree: pymoca.ast.Tree

    def source_hash(self) -> str:
        """SHA-256 over every file's relative name and content."""
        digest = hashlib.sha256()
        for path in self.files:
            digest.update(str(path.relative_to(self.folder)).encode())
            digest.update(path.read_bytes())
        return digest.hexdigest()

    def model_names(self) -> list[str]:
        """Fully qualified names of the non-partial models, in package order."""
        names: list[str] = []

        def visit(prefix: str, node) -> None:
            for name, cls in node.classes.items():
                qualified = f"{prefix}{name}"
                if cls.type == "model" and not cls.partial:
                    names.append(qualified)
                visit(qualified + ".", cls)

        visit("", self.tree)
        return names

    def model_class(self, qualified_name: str):
        """Return the (unflattened) class node of ``qualified_name``."""
        node = self.tree
        for part in qualified_name.split("."):
            if part not in node.classes:
                raise ModelNotFoundError(
                    f"model {qualified_name!r} not found in {self.folder}; available: "
                    + ", ".join(self.model_names())
                )
            node = node.classes[part]
        return node

    def descriptions(self, qualified_name: str) -> dict[str, str]:
        """Description strings of every declaration of the flattened model, by variable name."""
        flat = pymoca.tree.flatten(self.tree, pymoca.ast.ComponentRef.from_string(qualified_name))
        flat_class = next(iter(flat.classes.values()))
        return {name: symbol.comment or "" for name, symbol in flat_class.symbols.items()}

    def experiment(self, qualified_name: str) -> Experiment:
        """The model's ``experiment`` annotation, defaults where absent."""
        values = _annotation_values(self.model_class(qualified_name).annotation, "experiment")
        return Experiment(
            start_time=float(values.get("StartTime", 0.0)),
            stop_time=float(values.get("StopTime", 1.0)),
            tolerance=float(values.get("Tolerance", 1e-6)),
            interval=float(values["Interval"]) if "Interval" in values else None,
        )

    def model_description_text(self, qualified_name: str) -> str:
        """The class description string of the model."""
        return self.model_class(qualified_name).comment or ""


def _annotation_values(annotation, entry: str) -> dict[str, object]:
    """Scalar modifications of ``entry`` in a class annotation, e.g. experiment(StopTime=3)."""
    if annotation is None:
        return {}
    for argument in annotation.arguments:
        element = argument.value
        if getattr(element, "component", None) is None or element.component.name != entry:
            continue
        values = {}
        for modification in element.modifications:
            for inner in getattr(modification, "arguments", []):
                name = inner.value.component.name
                values[name] = inner.value.modifications[0].value
        return values
    return {}


def load_package(folder: str | Path) -> ModelicaPackage:
    """Parse every ``.mo`` file below ``folder``.

    Raises
    ------
    ModelicaSyntaxError
        Naming the file and line of the first syntax error in any file.
    FileNotFoundError
        When ``folder`` holds no Modelica file.
    """
    folder = Path(folder).resolve()
    files = tuple(sorted(folder.rglob("*.mo")))
    if not files:
        raise FileNotFoundError(f"{folder}: no Modelica (.mo) files found")
    tree = None
    for path in files:
        parsed = _parse_file(path)
        if tree is None:
            tree = parsed
        else:
            tree.extend(parsed)
    return ModelicaPackage(folder=folder, files=files, tree=tree)


def _parse_file(path: Path) -> pymoca.ast.Tree:
    text = path.read_text(encoding="utf-8")
    try:
        return pymoca.parser.parse(text)
    except pymoca.parser.ModelicaSyntaxError as error:
        message = str(error)
        match = _LINE_IN_MESSAGE.search(message)
        reason = _LINE_IN_MESSAGE.sub("", message).strip()
        raise ModelicaSyntaxError(str(path), int(match.group(1)) if match else None, reason) from None
