"""Where the shared Modelica libraries are and how they are unpacked into the build folder."""
from __future__ import annotations

import os
import tarfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
#: Unpacked libraries live here (ignored by git), one folder per tarball.
UNPACK_ROOT = REPO / "build" / "libraries"
MSL_TARBALL = "ModelicaStandardLibrary-4.0.0.tar.gz"
COMPLIANCE_TARBALL = "ModelicaCompliance-9734eb1.tar.gz"


def shared_libraries_folder() -> Path:
    """The folder of the shared Modelica tarballs and reference results.

    ``$DIPC_SHARED/modelica-libraries`` when DIPC_SHARED is set, else
    ``<repo>/../shared/modelica-libraries`` (CI clones the repository beside ``shared/``).

    Raises
    ------
    FileNotFoundError
        When the folder does not exist, naming where it was looked for and the override.
    """
    shared = Path(os.environ["DIPC_SHARED"]) if os.environ.get("DIPC_SHARED") else REPO.parent / "shared"
    folder = shared / "modelica-libraries"
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no shared Modelica libraries there; set DIPC_SHARED to the folder "
                                "that holds modelica-libraries/")
    return folder


def unpack(tarball: Path, target_root: Path = UNPACK_ROOT) -> Path:
    """Unpack ``tarball`` into ``target_root`` once; return ``target_root``.

    A marker ``.<tarball name>.unpacked``, written after the last member, tells a second call that
    the tree is complete: it returns at once. Extraction is refused, before
    anything is written, when a member would land outside the target folder (an absolute path, a
    ``..`` component, a link pointing out) or is a device or FIFO.

    Raises
    ------
    ValueError
        Naming the first unsafe member.
    """
    tarball = Path(tarball)
    target = Path(target_root)
    marker = target / f".{tarball.name}.unpacked"
    if marker.exists():
        return target
    target.mkdir(parents=True, exist_ok=True)
    resolved_target = target.resolve()
    with tarfile.open(tarball, "r:*") as archive:
        members = archive.getmembers()
        for member in members:
            _check_member(member, resolved_target, tarball)
        # the "data" filter repeats the checks above inside tarfile and drops unsafe permissions
        archive.extractall(target, members=members, filter="data")
    marker.write_text(f"unpacked from {tarball}\n")
    return target


def _check_member(member: tarfile.TarInfo, target: Path, tarball: Path) -> None:
    """Raise ValueError when ``member`` would be written outside ``target`` or is not a plain file,
    folder or in-tree link."""
    destination = (target / member.name).resolve()
    if not destination.is_relative_to(target):
        raise ValueError(f"{tarball}: member {member.name!r} would be written outside {target}; refused")
    if member.issym() or member.islnk():
        base = destination.parent if member.issym() else target
        if not (base / member.linkname).resolve().is_relative_to(target):
            raise ValueError(f"{tarball}: link {member.name!r} -> {member.linkname!r} points outside {target}; "
                             "refused")
    elif not (member.isfile() or member.isdir()):
        raise ValueError(f"{tarball}: member {member.name!r} is neither a file, a folder nor a link; refused")


def msl_folder() -> Path:
    """The unpacked MSL 4.0.0: the folder holding ``Modelica/``, ``ModelicaServices/`` and ``Complex.mo``."""
    return unpack(shared_libraries_folder() / MSL_TARBALL) / "ModelicaStandardLibrary-4.0.0"


def compliance_folder() -> Path:
    """The unpacked compliance suite: the folder holding the ``ModelicaCompliance/`` package."""
    return unpack(shared_libraries_folder() / COMPLIANCE_TARBALL) / "ModelicaCompliance-9734eb1"


def msl_reference_folder() -> Path:
    """``msl-reference-results/`` of the shared folder: ``<Example>/<Name>.csv.gz`` and
    ``<Example>/comparisonSignals.txt``."""
    return shared_libraries_folder() / "msl-reference-results"
