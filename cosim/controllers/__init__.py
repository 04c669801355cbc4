"""Controller FMUs of the suite (Python, pythonfmu, FMI 2.0 Co-Simulation) and their builder.

Each controller is one module here; :mod:`controller_base` holds the shared interface. The
modules are FMU sources: :func:`build_controllers` packs each with its dependencies and, for
the state-feedback designs, the plant linearisation it designs its gain on. :mod:`.native`
builds the same state-feedback controllers as native FMUs from Modelica, gains designed in Python.
"""
from __future__ import annotations

import hashlib
import io
import json
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path

from fmu.files import write_atomically

from ..errors import ControllerBuildError
from .controller_base import LINEARISATION_FILE

SOURCE_DIRECTORY = Path(__file__).resolve().parent
MANIFEST_FILE = "build-manifest.json"


@dataclass(frozen=True)
class ControllerSpec:
    """What goes into one controller FMU.

    Parameters
    ----------
    model_name : str
        FMU model name (the FMU file is ``<model_name>.fmu``; must match the class name).
    modules : tuple[str, ...]
        Source modules, the controller's own first, then those it imports.
    plant : str or None
        Model name of the plant whose linearisation is packed, or None (no design model).
    """

    model_name: str
    modules: tuple[str, ...]
    plant: str | None


CONTROLLERS = (
    ControllerSpec("LqrController", ("lqr.py", "controller_base.py"), "InvertedDoublePendulum"),
    ControllerSpec("PolePlacementController", ("pole_placement.py", "controller_base.py"), "InvertedDoublePendulum"),
    ControllerSpec("OpenLoopController", ("open_loop.py", "controller_base.py"), None),
    ControllerSpec("GantryController", ("gantry.py", "lqr.py", "controller_base.py"), "GantryDoublePendulum"),
)


def find_plant_fmu(plant_fmu_dir: Path | str, model_name: str) -> Path:
    """Return the plant FMU ``model_name`` under ``plant_fmu_dir`` (FMI 2.0 preferred: the
    linearisation does not depend on the FMI version)."""
    plant_fmu_dir = Path(plant_fmu_dir)
    for candidate in (plant_fmu_dir / "fmi2" / f"{model_name}.fmu", plant_fmu_dir / "fmi3" / f"{model_name}.fmu",
                      plant_fmu_dir / f"{model_name}.fmu"):
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"plant FMU {model_name}.fmu not found under {plant_fmu_dir} (fmi2/, fmi3/ or top level)")


def linearisation_json(plant_fmu: Path | str, parameters: dict | None = None) -> str:
    """The plant's linearisation at the zero state as the JSON text controllers read.

    Parameters
    ----------
    plant_fmu : Path
        Plant FMU; linearised with ``fmu.linearise.linearise`` (directional derivatives).
    parameters : dict or None
        Plant parameter values (SI) to linearise at; None for the FMU's defaults.
    """
    from fmu.linearise import linearise  # the build stage: only needed when building

    linearisation = linearise(Path(plant_fmu), parameters)
    return json.dumps({
        "plant": Path(plant_fmu).name,
        "parameters": parameters or {},
        "state_names": list(linearisation.state_names),
        "input_names": list(linearisation.input_names),
        "A": [[float(v) for v in row] for row in linearisation.A],
        "B": [[float(v) for v in row] for row in linearisation.B],
    }, indent=1)


def build_controllers(plant_fmu_dir: Path | str, out_dir: Path | str, force: bool = False,
                      plant_parameters: dict[str, float] | None = None) -> list[Path]:
    """Build every controller FMU into ``out_dir/controllers/``; return their paths.

    An FMU is rebuilt only when the hash of what goes into it (sources, packed linearisation,
    pythonfmu version) differs from the one recorded at its last build, or ``force`` is set.

    Parameters
    ----------
    plant_fmu_dir : Path
        Folder of the plant FMUs (``build/fmus``), for the linearisations.
    out_dir : Path
        Build output folder; the FMUs go to its ``controllers/`` subfolder.
    force : bool
        Rebuild even when nothing changed.
    plant_parameters : dict or None
        Plant parameters (``m1``, ``l1``, ... in SI units) the gains are designed for; None for
        the plant FMUs' defaults.

    Raises
    ------
    ControllerBuildError
        When pythonfmu fails on a source.
    FileNotFoundError
        When a plant FMU needed for a linearisation is missing.
    """
    return [path for path, _ in _build_all(plant_fmu_dir, out_dir, force, plant_parameters)]


def dipc_plants_among(built_fmus) -> set[str]:
    """The DIPC plants (model names the controllers are designed on) among ``built_fmus``."""
    plants = {spec.plant for spec in CONTROLLERS if spec.plant}
    return {fmu.model_name.split(".")[-1] for fmu in built_fmus} & plants


def build_for_dipc_build(out_dir: Path | str, plant_fmus) -> list[Path]:
    """``dipc build`` hook (``fmu.commands.EXTRA_BUILDERS``): build, next to the plant FMUs just
    built in ``out_dir``, the Python and native controllers of the DIPC plants among them (none
    for a build of other models); return those (re)built, for its report."""
    from .native import build_native_controllers

    built_plants = dipc_plants_among(plant_fmus)
    specs = [spec for spec in CONTROLLERS if spec.plant in built_plants]
    if not specs:
        return []
    specs += [spec for spec in CONTROLLERS if spec.plant is None]  # plant-independent: with any DIPC plant
    return ([path for path, rebuilt in _build_all(out_dir, out_dir, specs=specs) if rebuilt]
            + [built.path for built in build_native_controllers(out_dir) if built.rebuilt])


def _build_all(plant_fmu_dir, out_dir, force: bool = False, plant_parameters=None,
               specs: list[ControllerSpec] | tuple = CONTROLLERS) -> list[tuple[Path, bool]]:
    """(FMU path, whether it was rebuilt now) for each of ``specs``; see :func:`build_controllers`."""
    destination = Path(out_dir) / "controllers"
    # the plants are linearised before the folder is made: a missing plant leaves no empty folder
    linearisations = {plant: linearisation_json(find_plant_fmu(plant_fmu_dir, plant), plant_parameters)
                      for plant in sorted({spec.plant for spec in specs if spec.plant})}
    destination.mkdir(parents=True, exist_ok=True)
    manifest_path = destination / MANIFEST_FILE
    manifest = json.loads(manifest_path.read_text()) if manifest_path.is_file() else {}
    built = []
    for spec in specs:
        linearisation = linearisations.get(spec.plant)
        fmu_path = destination / f"{spec.model_name}.fmu"
        content_hash = _content_hash(spec, linearisation)
        rebuild = force or manifest.get(spec.model_name) != content_hash or not fmu_path.is_file()
        if rebuild:
            _build_one(spec, linearisation, fmu_path)
            manifest[spec.model_name] = content_hash
            write_atomically(manifest_path, json.dumps(manifest, indent=1, sort_keys=True))
        built.append((fmu_path, rebuild))
    return built


def _content_hash(spec: ControllerSpec, linearisation: str | None) -> str:
    digest = hashlib.sha256(version("pythonfmu").encode())
    digest.update(Path(__file__).read_bytes())  # the builder too: it completes what pythonfmu writes
    for module in spec.modules:
        digest.update(module.encode())
        digest.update((SOURCE_DIRECTORY / module).read_bytes())
    digest.update((linearisation or "").encode())
    return digest.hexdigest()


def _build_one(spec: ControllerSpec, linearisation: str | None, fmu_path: Path) -> None:
    """Run pythonfmu's builder in a child interpreter: it imports the source as a top-level
    module and edits ``sys.path``, which must not leak into this process."""
    with tempfile.TemporaryDirectory(prefix="dipc-controller-") as staging:
        project_files = [str(SOURCE_DIRECTORY / module) for module in spec.modules[1:]]
        if linearisation is not None:
            linearisation_path = Path(staging) / LINEARISATION_FILE
            linearisation_path.write_text(linearisation)
            project_files.append(str(linearisation_path))
        command = [sys.executable, "-m", "pythonfmu", "build", "-f", str(SOURCE_DIRECTORY / spec.modules[0]),
                   "-d", staging, *project_files]
        completed = subprocess.run(command, capture_output=True, text=True, cwd=staging)
        produced = Path(staging) / f"{spec.model_name}.fmu"
        if completed.returncode != 0 or not produced.is_file():
            raise ControllerBuildError(
                f"pythonfmu could not build {spec.model_name} from {spec.modules[0]}:\n{completed.stderr[-2000:]}")
        complete_model_structure(produced)
        shutil.move(str(produced), fmu_path)


def complete_model_structure(fmu_path: Path) -> None:
    """Add the ``<InitialUnknowns>`` pythonfmu 0.7 leaves out of an FMI 2.0 modelDescription.xml.

    FMI 2.0 (section 2.2.8) requires every output and calculated parameter whose ``initial`` is
    ``approx`` or ``calculated`` (the default for both) among the InitialUnknowns. They are listed
    without a ``dependencies`` attribute, which the standard reads as "depends on every known":
    true of a gain designed from all the weights, and of a force computed from every input.
    """
    with zipfile.ZipFile(fmu_path) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    root = ET.fromstring(entries["modelDescription.xml"])
    structure = root.find("ModelStructure")
    if structure is None:
        structure = ET.SubElement(root, "ModelStructure")
    if structure.find("InitialUnknowns") is not None:
        return
    initial_unknowns = ET.SubElement(structure, "InitialUnknowns")  # last: Outputs, Derivatives come first
    for index, variable in enumerate(root.find("ModelVariables").iter("ScalarVariable"), start=1):
        if (variable.get("causality") in ("output", "calculatedParameter")
                and variable.get("initial", "calculated") in ("approx", "calculated")):
            ET.SubElement(initial_unknowns, "Unknown", {"index": str(index)})
    ET.indent(root, space="\t")
    entries["modelDescription.xml"] = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    content = io.BytesIO()
    with zipfile.ZipFile(content, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in entries.items():
            archive.writestr(name, data)
    write_atomically(fmu_path, content.getvalue())
