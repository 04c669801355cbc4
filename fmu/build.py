"""Build FMUs from Modelica: pymoca -> CasADi -> C -> gcc -> zip.

Each FMU holds Model Exchange and Co-Simulation. A build is skipped when neither the Modelica
source nor the exporter (this package's Python and C files) changed: the content hash of both is
stored next to the FMU and is also the FMU's instantiation token.
"""
from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import io
import json
import os
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import casadi
import fmpy
import pymoca

from .errors import (CompilationError, CompilerNotFoundError, MissingLibraryError, ModelicaSyntaxError,
                     ModelNotFoundError, UnsupportedModelError)
from .archive import platform_folders
from .files import write_atomically
from .frontend import Experiment, ModelicaPackage, explain_failure, load_package
from .model_description import (ModelHeader, dependency_map, fmi2_model_description, fmi3_model_description,
                                initial_dependency_map)
from .rumoca_frontend import RumocaPackage
from .symbolic import ExplicitModel, explicit_model
from .codegen import write_model_sources
from .variables import VariableTable, variable_table, write_variable_attributes

EXPORTER_FOLDER = Path(__file__).resolve().parent
WRAPPER_FOLDER = EXPORTER_FOLDER / "c"
FMI_HEADERS = Path(fmpy.__file__).resolve().parent / "c-code"
FMI_VERSIONS = (2, 3)
#: The FMU's generationTool for each front end (its version and CasADi's).
GENERATION_TOOLS = {
    "pymoca": f"dipc-suite (pymoca {pymoca.__version__}, CasADi {casadi.__version__})",
    "rumoca": f"dipc-suite (rumoca {importlib.metadata.version('rumoca')}, CasADi {casadi.__version__})",
}
FRONT_ENDS = tuple(GENERATION_TOOLS)


@dataclass(frozen=True)
class BuiltFmu:
    """An FMU on disk and whether this call rebuilt it."""

    model_name: str
    fmi_version: int
    path: Path
    content_hash: str
    rebuilt: bool


EXPORTER_MODULES = ("archive", "build", "class_index", "codegen", "errors", "events", "files", "frontend",
                    "index_reduction", "initial_unknowns", "model_description", "pymoca_compat", "rumoca_frontend",
                    "rumoca_ir", "symbolic", "variables")


def exporter_hash() -> str:
    """SHA-256 of the exporter: the Python modules and C wrapper that make an FMU."""
    digest = hashlib.sha256()
    sources = [EXPORTER_FOLDER / f"{module}.py" for module in EXPORTER_MODULES] + sorted(WRAPPER_FOLDER.glob("*.[ch]"))
    for path in sources:
        digest.update(str(path.relative_to(EXPORTER_FOLDER)).encode())
        digest.update(path.read_bytes())
    for tool in GENERATION_TOOLS.values():
        digest.update(tool.encode())
    return digest.hexdigest()


def find_compiler() -> str:
    """Path of the C compiler ($CC, else gcc, else cc)."""
    candidates = [os.environ["CC"]] if os.environ.get("CC") else ["gcc", "cc"]
    for candidate in candidates:
        found = shutil.which(candidate)
        if found:
            return found
    raise CompilerNotFoundError(
        f"no C compiler found (looked for {', '.join(candidates)} on PATH); install gcc or set CC"
    )


@dataclass(frozen=True)
class ModelFailure:
    """A model that did not build, and why (an error of this stage, with its message)."""

    model_name: str
    error: Exception


@dataclass(frozen=True)
class BuildReport:
    """What :func:`build_models` built and which models failed."""

    built: list[BuiltFmu]
    failures: list[ModelFailure]


def select_models(package: ModelicaPackage, model_names: list[str] | None = None) -> list[str]:
    """The models to build: ``model_names`` (a short name is accepted when it is unique), else
    the models with an ``experiment`` annotation, else every non-partial model."""
    if model_names:
        return list(dict.fromkeys(package.resolve_model_name(name) for name in model_names))
    return package.models_with_experiment() or package.model_names()


def build_models(modelica_folder: str | Path, out_dir: str | Path, model_names: list[str] | None = None,
                 force: bool = False, libraries: tuple | list = (), front_end: str = "pymoca") -> BuildReport:
    """Build the selected models of ``modelica_folder`` (:func:`select_models`) as FMI 2.0 and
    3.0 FMUs; a model that fails is reported and the others are still built.

    FMUs are written to ``out_dir/fmi2/<Identifier>.fmu`` and ``out_dir/fmi3/<Identifier>.fmu``.

    Parameters
    ----------
    libraries : list of folders
        Packages the models use (like MODELICAPATH): each a package folder or a folder of packages.
    front_end : {"pymoca", "rumoca"}
        Which Modelica front end flattens the models (rumoca: the Standard Library too).

    Raises
    ------
    ModelicaSyntaxError, ModelNotFoundError, UnsupportedModelError, FileNotFoundError
        For errors that concern every model: a file that does not parse, an unknown or ambiguous
        model name, two models that would share an FMU file, a missing folder.
    """
    if front_end not in FRONT_ENDS:
        raise ValueError(f"front end {front_end!r}: expected one of {', '.join(FRONT_ENDS)}")
    package = (RumocaPackage(Path(modelica_folder), tuple(map(Path, libraries))) if front_end == "rumoca"
               else load_package(modelica_folder, libraries))
    names = select_models(package, model_names)
    by_identifier: dict[str, list[str]] = {}
    for name in names:  # the FMU is named by the last part of the model name
        by_identifier.setdefault(name.split(".")[-1], []).append(name)
    clashes = {identifier: models for identifier, models in by_identifier.items() if len(models) > 1}
    if clashes:
        raise UnsupportedModelError("; ".join(f"models {', '.join(models)} would all be built as {identifier}.fmu"
                                              for identifier, models in clashes.items()))
    source_and_exporter = hashlib.sha256((package.source_hash() + exporter_hash()).encode()).hexdigest()
    built, failures = [], []
    for name in names:
        translation = functools.cache(functools.partial(translate_model, package, name))  # once for both versions
        try:
            built += [build_model(package, name, version, Path(out_dir), source_and_exporter, force, translation)
                      for version in FMI_VERSIONS]
        except (UnsupportedModelError, MissingLibraryError, ModelNotFoundError, ModelicaSyntaxError,
                CompilationError, CompilerNotFoundError) as error:  # a library file's syntax: parsed on use
            failures.append(ModelFailure(name, error))
        except Exception as error:  # CasADi or pymoca past the translation: reported as this model's failure
            if isinstance(package, RumocaPackage):  # a defect of the IR translation: this model's failure, named
                failures.append(ModelFailure(name, UnsupportedModelError(
                    f"{name}: the translation of rumoca's IR failed ({type(error).__name__}: {error}); this is a "
                    "defect of dipc-suite's front end, not of the model")))
                continue
            failures.append(ModelFailure(name, explain_failure(package, name, error)))
    return BuildReport(built, failures)


def build_package(modelica_folder: str | Path, out_dir: str | Path, model_names: list[str] | None = None,
                  force: bool = False, libraries: tuple | list = ()) -> list[BuiltFmu]:
    """:func:`build_models`, raising the first model's error instead of reporting it."""
    report = build_models(modelica_folder, out_dir, model_names, force, libraries)
    if report.failures:
        raise report.failures[0].error
    return report.built


@dataclass(frozen=True)
class ModelTranslation:
    """What every FMI version of a model's FMU is made from: the explicit model, its variable
    table and the dependencies of its ModelStructure."""

    model: ExplicitModel
    table: VariableTable
    dependencies: dict
    initial_dependencies: dict
    experiment: Experiment


def translate_model(package: ModelicaPackage, model_name: str) -> ModelTranslation:
    """Translate ``model_name`` (type checks, pymoca, the symbolic middle) for :func:`build_model`."""
    if isinstance(package, RumocaPackage):
        model = package.explicit_model(model_name)
    else:
        try:
            package.check_types(model_name)
            model = explicit_model(package, model_name)
        except Exception as error:  # pymoca and CasADi raise bare errors: say what they mean, no traceback
            raise explain_failure(package, model_name, error) from error
    table = variable_table(model)
    dependencies = dependency_map(model, table)
    return ModelTranslation(model, table, dependencies, initial_dependency_map(model, table, dependencies),
                            package.experiment(model_name))


def build_model(package: ModelicaPackage, model_name: str, fmi_version: int, out_dir: Path,
                source_and_exporter_hash: str, force: bool = False,
                translation: Callable[[], ModelTranslation] | None = None) -> BuiltFmu:
    """Build one FMU unless an up-to-date one exists; see :func:`build_package`.

    ``translation`` gives the model's :class:`ModelTranslation` (default: translate it now);
    :func:`build_models` passes a cached one, so both FMI versions share one translation.
    """
    identifier = model_name.split(".")[-1]
    fmu_path = out_dir / f"fmi{fmi_version}" / f"{identifier}.fmu"
    stamp_path = fmu_path.with_suffix(".build.json")
    content_hash = hashlib.sha256(f"{source_and_exporter_hash}:{model_name}:{fmi_version}".encode()).hexdigest()
    if not force and fmu_path.exists() and stamp_path.exists():
        if json.loads(stamp_path.read_text()).get("content_hash") == content_hash:
            return BuiltFmu(model_name, fmi_version, fmu_path, content_hash, rebuilt=False)

    compiler = find_compiler()
    translated = (translation or functools.partial(translate_model, package, model_name))()
    model, table, experiment = translated.model, translated.table, translated.experiment
    token = "{" + str(uuid.UUID(content_hash[:32])) + "}"
    front_end = "rumoca" if isinstance(package, RumocaPackage) else "pymoca"
    header = ModelHeader(model_name, identifier, token, model.description, GENERATION_TOOLS[front_end], experiment)
    writer = fmi2_model_description if fmi_version == 2 else fmi3_model_description
    xml = writer(header, table, translated.dependencies, translated.initial_dependencies)

    fmu_path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"dipc-{identifier}-") as work:
        work_dir = Path(work)
        generated = write_model_sources(model, table, identifier, token, experiment.tolerance, work_dir)
        generated.append(write_variable_attributes(table, work_dir))
        wrapper = [WRAPPER_FOLDER / "fmu_core.c", WRAPPER_FOLDER / f"fmi{fmi_version}Functions.c"]
        binary = work_dir / f"{identifier}.so"
        _compile(compiler, wrapper + generated, [work_dir, WRAPPER_FOLDER, FMI_HEADERS], binary)
        content = io.BytesIO()
        with zipfile.ZipFile(content, "w", zipfile.ZIP_DEFLATED) as archive:
            archive.writestr("modelDescription.xml", xml)
            archive.write(binary, f"binaries/{platform_folders(fmi_version)[0]}/{identifier}.so")
            for source in wrapper + generated + [WRAPPER_FOLDER / "fmu_core.h", work_dir / "model_config.h",
                                                 work_dir / "model_casadi.h"]:
                archive.write(source, f"sources/{source.name}")
        write_atomically(fmu_path, content.getvalue())  # an interrupted build leaves no half FMU
    write_atomically(stamp_path, json.dumps({"content_hash": content_hash, "model": model_name, "fmi_version": fmi_version}))
    return BuiltFmu(model_name, fmi_version, fmu_path, content_hash, rebuilt=True)


def _compile(compiler: str, sources: list[Path], include_dirs: list[Path], output: Path) -> None:
    command = [compiler, "-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-std=c99", "-Wall", "-Wno-unused-variable",
               "-Wno-unused-parameter", "-Wno-unused-function",
               *[f"-I{d}" for d in include_dirs], *map(str, sources), "-o", str(output), "-lm"]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise CompilationError(f"{compiler} failed (exit {result.returncode}):\n{result.stderr.strip()}")
