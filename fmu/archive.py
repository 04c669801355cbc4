"""Open an FMU file safely: every problem of the archive is found before anything runs.

An FMU is a zip of XML and native code from anywhere. Before a single file is extracted, this
module checks that it is a zip, that no entry would land outside the target folder (zip slip),
that modelDescription.xml exists and passes fmpy's schema validation, that the FMI version is
supported and that a binary for this platform is present. Extraction then writes only inside
the target folder.
"""
from __future__ import annotations

import platform
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from fmpy.model_description import ModelDescription, ValidationError, read_model_description

SUPPORTED_FMI_MAJOR_VERSIONS = (2, 3)


class FmuFileError(ValueError):
    """The FMU file is unusable; the message names the file and the problem."""

    def __init__(self, path: Path, problem: str):
        self.path = path
        self.problem = problem
        super().__init__(f"{path}: {problem}")


@dataclass(frozen=True)
class OpenedFmu:
    """A checked FMU: its model description and the folder it was extracted to."""

    path: Path
    model_description: ModelDescription
    unzip_directory: Path

    @property
    def fmi_major(self) -> int:
        return int(self.model_description.fmiVersion.split(".")[0])


def platform_folders(fmi_major: int) -> tuple[str, ...]:
    """The ``binaries/`` folder names of this machine, for FMI ``fmi_major``, preferred first."""
    machine = platform.machine().lower()
    bits64 = machine in ("x86_64", "amd64", "aarch64", "arm64")
    if fmi_major == 2:
        return ("linux64",) if bits64 else ("linux32",)
    return (f"{'x86_64' if machine in ('x86_64', 'amd64') else machine}-linux",)


def _escaping_entries(archive: zipfile.ZipFile) -> list[str]:
    escaping = []
    for name in archive.namelist():
        pure = PurePosixPath(name.replace("\\", "/"))
        if pure.is_absolute() or ".." in pure.parts or (pure.parts and pure.parts[0].endswith(":")):
            escaping.append(name)
    return escaping


def _declared_fmi_version(path: Path, xml: bytes) -> str:
    """The fmiVersion attribute, read before schema validation so an old FMU gets the plain reason."""
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as error:
        raise FmuFileError(path, f"modelDescription.xml is not well-formed XML: {error}") from None
    return root.get("fmiVersion", "(missing)")


def check_fmu(path: str | Path) -> ModelDescription:
    """Check ``path`` without extracting it; return its model description.

    Raises
    ------
    FileNotFoundError
        When the file does not exist.
    FmuFileError
        Not a zip; entries escaping the extraction folder; no or invalid modelDescription.xml;
        unsupported FMI version; no binary for this platform (and no sources).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such FMU file")
    if not zipfile.is_zipfile(path):
        raise FmuFileError(path, "not a zip archive (an FMU is a zip file with modelDescription.xml)")
    with zipfile.ZipFile(path) as archive:
        escaping = _escaping_entries(archive)
        if escaping:
            raise FmuFileError(path, f"entries would be written outside the extraction folder: {escaping}")
        names = set(archive.namelist())
        if "modelDescription.xml" not in names:
            raise FmuFileError(path, "no modelDescription.xml at the root of the archive")
        version = _declared_fmi_version(path, archive.read("modelDescription.xml"))
        if not version.split(".")[0].isdigit() or int(version.split(".")[0]) not in SUPPORTED_FMI_MAJOR_VERSIONS:
            raise FmuFileError(path, f"FMI version {version!r} is not supported (2.0 and 3.0 are)")
        try:
            description = read_model_description(str(path), validate=True)
        except ValidationError as error:
            raise FmuFileError(path, "modelDescription.xml fails the FMI schema: " + "; ".join(error.problems)) from None
        except Exception as error:  # fmpy raises lxml errors and bare Exceptions for unreadable XML
            raise FmuFileError(path, f"modelDescription.xml cannot be read: {error}") from None
        major = int(version.split(".")[0])
        identifiers = {interface.modelIdentifier for interface in (description.coSimulation, description.modelExchange)
                       if interface is not None}
        if not identifiers:  # e.g. an FMI 3.0 FMU for Scheduled Execution only
            raise FmuFileError(path, "neither a Co-Simulation nor a Model Exchange interface: nothing to run")
        folders = platform_folders(major)
        binaries = [f"binaries/{folder}/{identifier}.so" for folder in folders for identifier in identifiers]
        if not any(binary in names for binary in binaries):
            raise FmuFileError(path, f"no binary for this platform: expected one of {binaries}")
    return description


def open_fmu(path: str | Path, unzip_directory: str | Path) -> OpenedFmu:
    """Check ``path`` (see :func:`check_fmu`) and extract it into ``unzip_directory``, which must be empty or new."""
    path = Path(path)
    description = check_fmu(path)
    target = Path(unzip_directory)
    target.mkdir(parents=True, exist_ok=True)
    if any(target.iterdir()):
        raise FileExistsError(f"{target}: extraction folder is not empty")
    with zipfile.ZipFile(path) as archive:
        archive.extractall(target)
    return OpenedFmu(path=path, model_description=description, unzip_directory=target)
