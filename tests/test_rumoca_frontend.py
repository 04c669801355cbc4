"""The rumoca front end (``dipc build --front-end rumoca``): rumoca's IR through the symbolic middle.

Truth: the first-principles model of ``validation.truth`` (sympy's Lagrange equations) for the
DIPC plants, both the equation-based ones and the component model that needs index reduction;
closed forms for the array and function test models. The refusals name the file and line.
"""
import re
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from fmu.errors import UnsupportedModelError
from fmu.rumoca_frontend import RumocaPackage
from model_files import write_model
from validation import truth

REPO = Path(__file__).resolve().parents[1]
STATE_ORDER = ["x", "theta1", "theta2", "v", "omega1", "omega2"]


def _derivatives(model, state: dict, inputs: dict, parameters: dict) -> dict:
    function = ca.Function("f", [model.time, model.x, model.u, model.p], [model.state_derivatives])
    value = function(0.0, [state[v.name] for v in model.states], [inputs.get(v.name, v.start) for v in model.inputs],
                     [parameters.get(v.name, v.start) for v in model.parameters])
    return dict(zip((v.name for v in model.states), np.array(value).ravel()))


@pytest.mark.parametrize("model_name, configuration", [
    ("DIPC.InvertedDoublePendulum", "inverted"),
    ("DIPC.GantryDoublePendulum", "gantry"),
    ("DIPC.Components.InvertedDoublePendulum", "inverted"),
], ids=["inverted", "gantry", "components-index-reduced"])
def test_dipc_plants_through_rumoca_equal_the_lagrange_truth(model_name, configuration):
    model = RumocaPackage(REPO / "modelica").explicit_model(model_name)
    assert sorted(v.name for v in model.states) == sorted(STATE_ORDER)
    rng = np.random.default_rng(7)
    for _ in range(3):
        state = dict(zip(STATE_ORDER, rng.uniform(-1.0, 1.0, 6)))
        inputs = dict(zip(["F", "T1", "T2"], rng.uniform(-2.0, 2.0, 3)))
        parameters = {"m1": 1.3, "m2": 0.7, "m3": 0.9, "l1": 0.8, "l2": 1.1, "g": 9.81}
        derivative = _derivatives(model, state, inputs, parameters)
        expected = truth.state_derivative(0.0, [state[n] for n in STATE_ORDER], [inputs["F"], inputs["T1"], inputs["T2"]],
                                          truth.PlantParameters(configuration=configuration, **parameters))
        # both are exact expressions of the same mechanics evaluated in double precision: rounding only
        np.testing.assert_allclose([derivative[n] for n in STATE_ORDER], expected, rtol=1e-11, atol=1e-11)


def test_arrays_and_functions_through_rumoca_follow_their_closed_forms():
    package = RumocaPackage(REPO / "tests" / "modelica" / "CompilerTests")
    arrays = package.explicit_model("CompilerTests.Arrays")
    names = [v.name for v in arrays.states]
    assert names == ["x[1]", "x[2]", "x[3]", "x[4]"] + [f"q[{i},{j}]" for i in (1, 2) for j in (1, 2, 3)]
    x = np.linspace(0.5, 2.0, len(names))
    value = ca.Function("f", [arrays.x, arrays.p], [arrays.state_derivatives])(x, [v.start for v in arrays.parameters])
    rates = [1, 2, 3, 4] + [i + j for i in (1, 2) for j in (1, 2, 3)]  # der(x[i]) = -k[i] x[i], der(q) = -(i+j) q
    np.testing.assert_allclose(np.array(value).ravel(), -np.array(rates) * x, rtol=1e-15)

    functions = package.explicit_model("CompilerTests.Functions")
    evaluate = ca.Function("f", [functions.x], [functions.state_derivatives, functions.algebraic_values])
    derivative, algebraic = evaluate([0.5])
    assert float(derivative) == pytest.approx(-(0.5 ** 2 - 0.5 * 0.5 + 0.2), rel=1e-15)  # Horner of {1, -0.5, 0.2}
    values = dict(zip((v.name for v in functions.algebraics), np.array(algebraic).ravel()))
    assert values["r"] == pytest.approx(np.hypot(0.5, 1.0), rel=1e-15)
    assert values["phi"] == pytest.approx(np.arctan2(1.0, 0.5), rel=1e-15)


def test_a_model_with_events_is_refused_naming_file_and_line():
    package = RumocaPackage(REPO / "tests" / "modelica" / "EventsAndIndex")
    with pytest.raises(UnsupportedModelError, match=r"BouncingBall\.mo:\d+: .*not yet translated from rumoca's IR"):
        package.explicit_model("EventsAndIndex.BouncingBall")


def test_a_model_rumoca_rejects_is_refused_in_rumoca_words(tmp_path):
    folder = write_model(tmp_path, "package Broken\n  model M\n    Real x;\n  equation\n"
                                   "    der(x) = undeclared;\n  end M;\nend Broken;\n")
    with pytest.raises(UnsupportedModelError, match=r"Broken\.M: rumoca refused the model: .*undeclared"):
        RumocaPackage(folder).explicit_model("Broken.M")


def test_asserts_see_constants_and_discrete_bindings_folded(tmp_path):
    # ModelicaCompliance's arithmetic tests have this shape: a constant checked by an assert
    # through a function; the assert must see the constant's value, not a free symbol
    folder = write_model(tmp_path,
        "package Broken\n"
        "  function close\n    input Real a;\n    input Real b;\n    output Boolean result;\n"
        "  algorithm\n    result := abs(a - b) < 1e-9;\n  end close;\n"
        "  model M\n    constant Real r = 4711.2 + 1138.3;\n    Integer n = 3;\n    Real x(start = 1, fixed = true);\n"
        "  equation\n    der(x) = -n*x;\n    assert(close(r, 5849.5), \"r is not 5849.5\");\n  end M;\n"
        "end Broken;\n")
    model = RumocaPackage(folder).explicit_model("Broken.M")
    (condition, message), = model.assertions
    assert re.search(r"Broken\.mo:15: assert\(close\(r, 5849\.5\), \"r is not 5849\.5\"\)", message)
    # 4711.2 + 1138.3 = 5849.5 exactly enough for |a - b| < 1e-9: the condition is the constant 1
    holds = ca.Function("holds", [model.x, model.p], [condition])([1.0], [v.start for v in model.parameters])
    assert float(holds) == 1.0
    rate = ca.Function("f", [model.x, model.p], [model.state_derivatives])([2.0], [v.start for v in model.parameters])
    assert float(rate) == -6.0  # der(x) = -n x with the Integer n = 3 bound for all time


def test_a_file_that_does_not_parse_is_named_with_line_and_column(tmp_path):
    folder = write_model(tmp_path, "package Broken\n  model M\n    Real x(start = 1, fixed = true)\n"
                                   "  equation\n    der(x) = -x;\n  end M;\nend Broken;\n")
    with pytest.raises(UnsupportedModelError, match=r"Broken\.mo:4:3: syntax error: unexpected `equation`"):
        RumocaPackage(folder).explicit_model("Broken.M")
