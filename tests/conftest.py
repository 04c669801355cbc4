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
