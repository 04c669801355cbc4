"""Shared pytest configuration (append new fixtures below; keep this file minimal)."""
import sys
from pathlib import Path

# `make test` installs the package in editable mode; this makes a bare `.venv/bin/pytest` from a
# checkout import the same sources without that step.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import pytest  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
# Plant FMUs for the tests: built once, then reused while the Modelica source and exporter are
# unchanged (the build's content hash decides), so reruns cost nothing.
TEST_FMU_DIR = REPO / "build" / "test-fmus"


@pytest.fixture(scope="session")
def plant_fmus() -> dict:
    """{(configuration, fmi_version): Path} of the suite's plant FMUs, e.g. ("inverted", 2)."""
    from fmu.build import build_package

    configuration_of = {"DIPC.InvertedDoublePendulum": "inverted", "DIPC.GantryDoublePendulum": "gantry"}
    built = build_package(REPO / "modelica", TEST_FMU_DIR)
    return {(configuration_of[b.model_name], b.fmi_version): b.path for b in built}


@pytest.fixture(scope="session")
def upright(plant_fmus):
    """A (6x6) and the force column b of the upright plant's linearisation, in the suite's state order."""
    from design import force_model

    return force_model(plant_fmus[("inverted", 2)])


@pytest.fixture(scope="session")
def controllers(plant_fmus) -> dict:
    """{model name: Path} of the controller FMUs, built on the test plants' linearisations
    (rebuilt only when their sources or the linearisations change)."""
    from cosim.controllers import build_controllers

    plant_dir = plant_fmus[("inverted", 2)].parent.parent
    return {path.stem: path for path in build_controllers(plant_dir, plant_dir.parent / "test-cosim")}


#: Deliberate defects for the FMU checks to find, each a single edit of
#: modelica/DIPC/CartDoublePendulum.mo: {defect: (original text, replacement)}.
MODEL_DEFECTS = {
    # a velocity term: vanishes with its derivative at the equilibrium (the linearisation stays
    # right), keeps the mirror symmetry, but changes every motion
    "no_centrifugal": (" - sin(theta1)*omega1^2", ""),
    # an even term in an odd equation: the linearisation stays right, the mirror symmetry breaks
    "cos_centrifugal": ("sin(theta1)*omega1^2", "cos(theta1)*omega1^2"),
    # a mass term: changes the mass matrix, hence A and B
    "double_cart_mass": ("m1*axm1 + m2*axm2", "2*m1*axm1 + m2*axm2"),
    # the force never reaches the cart: only forced motions and the force column of B change
    "force_ignored": ("m3*axm3 = F;", "m3*axm3 = 0;"),
    # a parameter default changed by 5 %: the same equations, another system
    "heavier_cart_default": ('min = 0) = 1 "Mass of the cart"', 'min = 0) = 1.05 "Mass of the cart"'),
}


@pytest.fixture(scope="session")
def defective_plant_fmus(tmp_path_factory) -> dict:
    """{defect: Path} of FMI 2.0 InvertedDoublePendulum FMUs built with one :data:`MODEL_DEFECTS` each.

    Each is built by fmu.build.build_package in its own process, all at once:
    in the full test session pymoca's flattening has crashed (SIGSEGV) in-process after other
    tests had loaded many FMU binaries, and a separate process is also faster on two cores.
    """
    import shutil
    import subprocess

    builds = {}
    for defect, (original, replacement) in MODEL_DEFECTS.items():
        root = tmp_path_factory.mktemp(defect)
        shutil.copytree(REPO / "modelica", root / "modelica")
        source = root / "modelica" / "DIPC" / "CartDoublePendulum.mo"
        text = source.read_text()
        assert text.count(original) == 1, f"defect {defect}: {original!r} must occur once in {source.name}"
        source.write_text(text.replace(original, replacement))
        command = [sys.executable, "-c", "import sys; from fmu.build import build_package; "
                   "build_package(sys.argv[1], sys.argv[2], ['DIPC.InvertedDoublePendulum'])",
                   str(root / "modelica"), str(root / "fmus")]
        builds[defect] = (root, subprocess.Popen(command, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                                 text=True))
    built = {}
    for defect, (root, process) in builds.items():
        output, _ = process.communicate(timeout=300)
        assert process.returncode == 0, f"building defect {defect} failed:\n{output}"
        built[defect] = root / "fmus" / "fmi2" / "InvertedDoublePendulum.fmu"
    return built


@pytest.fixture(scope="session")
def faulty_fmu(tmp_path_factory) -> Path:
    """The misbehaving FMU of :mod:`faulty_fmu` (its fault chosen by parameters)."""
    from faulty_fmu import build_faulty_fmu

    return build_faulty_fmu(tmp_path_factory.mktemp("faulty-fmu"))


def pytest_sessionfinish(session, exitstatus):
    session.config.dipc_exit_status = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """Leave without C-level exit handlers once pytest has reported.

    PythonFMU 0.7's library destructor tears down its interpreter thread after Python has been
    finalised; in a process that loaded a PythonFMU controller it can crash the exit itself
    (SIGSEGV after every test passed). The outcome is known by now, so the process ends with it.
    """
    import os

    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(getattr(config, "dipc_exit_status", 0))


@pytest.fixture(scope="session")
def native_controllers(plant_fmus) -> dict:
    """{(identifier, fmi_version): Path} of the native controller FMUs (modelica/DIPC/Controllers)."""
    from cosim.controllers.native import build_native_controllers

    out = plant_fmus[("inverted", 2)].parent.parent.parent / "test-native"
    return {(built.model_name.rsplit(".", 1)[-1], built.fmi_version): built.path
            for built in build_native_controllers(out)}
