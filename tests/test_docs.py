"""The docs agree with the code: the conventions figure (docs/conventions.svg) draws the masses where
validation.truth puts them, the README's model names are accepted, the FMI conformance table names
tests that exist."""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from validation import truth

FIGURE = Path(__file__).resolve().parents[1] / "docs" / "conventions.svg"
#: As drawn: link lengths 90 and 80 px, theta1 = 25 deg, theta2 = 20 deg; the pivots (cart
#: centres) of the two panels, in SVG coordinates (y down).
L1_PX, L2_PX, THETA1, THETA2 = 90.0, 80.0, math.radians(25), math.radians(20)
PIVOTS = {"inverted": (120.0, 200.0), "gantry": (380.0, 60.0)}


@pytest.mark.parametrize("configuration", PIVOTS)
def test_the_figure_puts_the_masses_where_the_truth_does(configuration):
    circles = [(float(x), float(y)) for x, y in re.findall(r'<circle cx="([\d.]+)" cy="([\d.]+)"', FIGURE.read_text())]
    pivot = PIVOTS[configuration]
    drawn = [c for c in circles if abs(c[0] - pivot[0]) < 130 and (c[0] >= pivot[0])][:3]
    p = truth.PlantParameters(l1=1.0, l2=L2_PX / L1_PX, configuration=configuration)
    positions = truth.mass_positions(np.array([0.0, THETA1, THETA2, 0.0, 0.0, 0.0]), p)
    expected = [(pivot[0] + L1_PX * positions[f"xm{k}"], pivot[1] - L1_PX * positions[f"zm{k}"]) for k in (1, 2, 3)]
    # coordinates are written to 0.1 px, m3 drawn from the rounded m2: off by at most 0.1 px
    np.testing.assert_allclose(drawn, expected, atol=0.1)


def test_the_readme_model_names_for_dipc_build_are_what_dipc_build_accepts():
    """Every `--model DIPC.…` of the README names one model of the suite's package, and the short
    name the README says is ambiguous is (a short name it once gave as an example was refused)."""
    from fmu.errors import ModelNotFoundError
    from fmu.frontend import load_package

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    package = load_package(Path(__file__).resolve().parents[1] / "modelica")
    names = re.findall(r"--model\s+(DIPC\.[\w.]+)", readme)
    assert "DIPC.InvertedDoublePendulum" in names
    for name in names:
        assert package.resolve_model_name(name) == name
    assert "`InvertedDoublePendulum` is not" in " ".join(readme.split())
    with pytest.raises(ModelNotFoundError, match="ambiguous: DIPC.Components.InvertedDoublePendulum"):
        package.resolve_model_name("InvertedDoublePendulum")


def test_every_test_the_fmi_conformance_table_names_exists():
    """docs/fmi-conformance.md: the families issue 20 asks for each have a row, every row names a
    test, and each `tests/<file>.py::<test>` named is a test function of that file."""
    import ast

    repository = Path(__file__).resolve().parents[1]
    table = (repository / "docs" / "fmi-conformance.md").read_text()
    rows = [line for line in table.splitlines() if line.startswith("| ") and not line.startswith("| Family")]
    families = {row.split("|")[1].strip() for row in rows}
    required = {"Get/set Real", "Get/set Integer and Boolean", "Continuous states (Model Exchange)", "FMU state",
                "Directional derivatives", "Adjoint derivatives", "Serialisation",
                "Event indicators and event iteration", "Early return", "Terminate"}
    assert required <= families, f"families without a row: {required - families}"
    for row in rows:
        assert re.search(r"`tests/\w+\.py::test_\w+`", row), f"a row without a test: {row[:60]}"
    defined: dict[str, set[str]] = {}
    for file, test in re.findall(r"`(tests/\w+\.py)::(test_\w+)`", table):
        if file not in defined:
            tree = ast.parse((repository / file).read_text())
            defined[file] = {node.name for node in tree.body if isinstance(node, ast.FunctionDef)}
        assert test in defined[file], f"{file} has no test {test}"
