"""A modifier's right-hand side is taken in the scope the modification is written in (MLS 7.2.4).

In ``Falling body(g = g)`` inside a model with ``parameter Real g = 3``, ``body.g`` is 3, not
``body.g`` itself nor the default 1 of ``Falling``. Independent truth: ``der(v) = g`` from rest
gives v(t) = g t for the g the Modelica semantics selects, checked on the built FMUs. The same
holds for the names inside an array (``Rates rates(v = {g, 2*g})``): ``der(x) = v`` from x0
gives x(t) = x0 + v t.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pymoca.ast
import pytest
from fmpy import simulate_fmu

from fmu.build import build_models
from fmu.frontend import load_package

PACKAGE = Path(__file__).resolve().parent / "modelica" / "ModifierScope"
MODELS = ("OneLevel", "TwoLevel", "Extended",
          "ArrayOneLevel", "ArrayTwoLevel", "ArrayNested", "ArrayExtended", "ArrayEach", "ArraySubscripts")


@pytest.fixture(scope="module")
def modifier_fmus() -> dict:
    """{(model, fmi_version): Path}, built once (reused while sources and exporter are unchanged)."""
    out = Path(__file__).resolve().parents[1] / "build" / "test-modifier-scope-fmus"
    report = build_models(PACKAGE, out, list(MODELS))
    assert not report.failures, report.failures
    return {(b.model_name.split(".")[-1], b.fmi_version): b.path for b in report.built}


def test_the_flat_bindings_name_the_enclosing_parameter():
    package = load_package(PACKAGE)
    one_level = package._flat_tree("ModifierScope.OneLevel").classes["ModifierScope.OneLevel"].symbols
    assert one_level["body.g"].value.name == "g"
    two_level = package._flat_tree("ModifierScope.TwoLevel").classes["ModifierScope.TwoLevel"].symbols
    assert two_level["middle.g"].value.name == "g"
    assert two_level["middle.body.g"].value.name == "middle.g"


def flat_names(node) -> list[str]:
    """The names in a flat binding, in order: those of an array's elements and their operands."""
    if isinstance(node, pymoca.ast.ComponentRef):
        return [node.name]
    children = getattr(node, "values", None) or getattr(node, "operands", None) or []
    return [name for child in children for name in flat_names(child)]


@pytest.mark.parametrize("model, variable, names", [
    ("ArrayOneLevel", "rates.v", ["g", "g"]),  # {g, 2*g}: the enclosing g, not rates.g
    ("ArrayOneLevel", "scaled.v", ["g", "g"]),  # 2*{g, -g}: an array inside an expression
    ("ArrayTwoLevel", "middle.rates.v", ["middle.g", "middle.g"]),  # written in ArrayMiddle
    ("ArrayNested", "middle.rates.v", ["g", "g"]),  # written two levels up, in ArrayNested
    ("ArrayExtended", "part.v", ["part.gOuter", "part.gOuter"]),  # written in the extending class
])
def test_the_names_in_an_array_binding_are_the_enclosing_parameters(model, variable, names):
    symbols = load_package(PACKAGE)._flat_tree(f"ModifierScope.{model}").classes[f"ModifierScope.{model}"].symbols
    assert flat_names(symbols[variable].value) == names


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("model, outputs, accelerations", [
    ("OneLevel", ("v", "vDoubled"), (3.0, 6.0)),  # g = 3 and 2*g, not the inner default 1
    ("TwoLevel", ("v",), (3.0,)),  # the outer 3 through Middle, not Middle's 2 or the inner 1
    ("Extended", ("speed",), (3.0,)),
])
def test_the_fmu_falls_at_the_enclosing_models_g(modifier_fmus, version, model, outputs, accelerations):
    result = simulate_fmu(str(modifier_fmus[(model, version)]), stop_time=1.0, output_interval=0.25,
                          relative_tolerance=1e-10)
    for output, acceleration in zip(outputs, accelerations):
        # v = g t is linear: the integrator is exact up to rounding
        np.testing.assert_allclose(result[output], acceleration * result["time"], atol=1e-9)


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("model, outputs, starts, rates", [
    ("ArrayOneLevel", ("first", "second"), (0.0, 0.0), (3.0, 6.0)),  # {g, 2*g}, g = 3, not rates.g = 1
    ("ArrayOneLevel", ("scaledFirst", "scaledSecond"), (0.0, 0.0), (6.0, -6.0)),  # 2*{g, -g}
    ("ArrayTwoLevel", ("first", "second"), (0.0, 0.0), (3.0, -3.0)),  # {middle.g, -middle.g}, middle.g = g = 3
    ("ArrayNested", ("first", "second"), (0.0, 0.0), (3.0, 6.0)),  # the outer {g, 2*g}, not middle's {2, -2}
    ("ArrayExtended", ("first", "second"), (0.0, 0.0), (5.0, 10.0)),  # part.gOuter = gOuter = 5, not 3
    ("ArrayEach", ("first", "second"), (3.0, 3.0), (3.0, 6.0)),  # x(each start = g): both start at 3
    ("ArraySubscripts", ("first", "second"), (0.0, 0.0), (4.0, 3.0)),  # {w[2], w[1]}, w = {3, 4}
    ("ArraySubscripts", ("crossedFirst", "crossedSecond"), (0.0, 0.0), (3.0, 16.0)),  # {3, 2*4}, output 2*x[2]
])
def test_the_fmu_moves_at_the_enclosing_models_array(modifier_fmus, version, model, outputs, starts, rates):
    result = simulate_fmu(str(modifier_fmus[(model, version)]), stop_time=1.0, output_interval=0.25,
                          relative_tolerance=1e-10)
    for output, start, rate in zip(outputs, starts, rates):
        # x = x0 + v t is linear: the integrator is exact up to rounding
        np.testing.assert_allclose(result[output], start + rate * result["time"], atol=1e-9)


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_setting_the_enclosing_g_reaches_the_array_two_levels_down(modifier_fmus, version):
    """The array holds the parameter, not a copy of its default: g = 5 gives {5, -5}."""
    result = simulate_fmu(str(modifier_fmus[("ArrayTwoLevel", version)]), stop_time=1.0, output_interval=0.25,
                          relative_tolerance=1e-10, start_values={"g": 5.0})
    np.testing.assert_allclose(result["first"], 5.0 * result["time"], atol=1e-9)  # exact, as above
    np.testing.assert_allclose(result["second"], -5.0 * result["time"], atol=1e-9)


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_setting_the_enclosing_g_reaches_every_level(modifier_fmus, version):
    """The binding is to the parameter, not a copy of its default: g = 5 gives 5 all the way down."""
    result = simulate_fmu(str(modifier_fmus[("TwoLevel", version)]), stop_time=1.0, output_interval=0.25,
                          relative_tolerance=1e-10, start_values={"g": 5.0})
    np.testing.assert_allclose(result["v"], 5.0 * result["time"], atol=1e-9)  # exact, as above
