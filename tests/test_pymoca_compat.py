"""Each correction of fmu.pymoca_compat against what pymoca 0.12 does without it, evaluated
numerically on pymoca's own CasADi output."""
import math

import casadi as ca
import pymoca.parser
import pytest
from pymoca.backends.casadi.api import generate_model

from fmu import pymoca_compat

pymoca_compat.apply()


def residual_at(source: str, model: str = "M", **values) -> list[float]:
    """The model's residuals with its symbols (states, derivatives, ...) set to ``values``."""
    dae = generate_model(pymoca.parser.parse(source), model, {"check_balanced": False})
    symbols = [v.symbol for group in (dae.states, dae.der_states, dae.alg_states, dae.inputs, dae.parameters)
               for v in group]
    residual = ca.Function("r", symbols, [ca.vertcat(*dae.equations)])
    return [float(r) for r in ca.vertsplit(residual(*[values[s.name()] for s in symbols]))]


def test_division():
    """pymoca maps '/' to MX.__div__, gone from CasADi 3.8."""
    assert residual_at("model M Real w; equation der(w) = -w/4; end M;", w=2.0, **{"der(w)": 0.0}) == [0.5]


@pytest.mark.parametrize("modelica, numpy", [("asin", math.asin), ("acos", math.acos), ("atan", math.atan)])
def test_inverse_trigonometric_functions(modelica, numpy):
    source = f"model M Real w; equation der(w) = {modelica}(w); end M;"
    assert residual_at(source, w=0.3, **{"der(w)": 0.0}) == pytest.approx([-numpy(0.3)], rel=1e-15)


def test_atan2():
    source = "model M Real w; equation der(w) = atan2(w, 2); end M;"
    assert residual_at(source, w=-0.7, **{"der(w)": 0.0}) == pytest.approx([-math.atan2(-0.7, 2)], rel=1e-15)


def test_no_event_and_smooth_are_their_expression():
    source = "model M Real w; equation der(w) = noEvent(if w > 0 then w else 0) + smooth(1, 3*w); end M;"
    assert residual_at(source, w=2.0, **{"der(w)": 0.0}) == [-8.0]


@pytest.mark.parametrize("call", ["homotopy(2*w, 5)", "homotopy(actual = 2*w, simplified = 5)",
                                  "homotopy(simplified = 5, actual = 2*w)"])
def test_homotopy_is_its_actual_argument_positional_or_named(call):
    """Named arguments were dropped by the parser; here they are put in homotopy's order."""
    source = f"model M Real w; equation der(w) = {call}; end M;"
    assert residual_at(source, w=1.5, **{"der(w)": 0.0}) == [-3.0]


def test_assert_equations_are_collected_with_their_message():
    source = 'model M Real w; equation der(w) = -w; assert(w < 2, "w too large"); end M;'
    dae = generate_model(pymoca.parser.parse(source), "M", {"check_balanced": False})
    [(condition, message)] = dae.assertions
    assert message == "w too large"
    holds = ca.Function("holds", [dae.states[0].symbol], [condition])
    assert float(holds(1.0)) == 1.0 and float(holds(3.0)) == 0.0
    assert len(dae.equations) == 1


def test_function_of_a_package_is_callable():
    """CasADi refused the dotted Function name P.f."""
    source = ("package P function f input Real a; output Real b; algorithm b := 2*a + 1; end f; "
              "model M Real x; equation der(x) = -f(x); end M; end P;")
    assert residual_at(source, "P.M", x=2.0, **{"der(x)": 0.0}) == [5.0]


def test_patched_parser_keeps_its_own_cache(tmp_path):
    """A tree parsed (and cached by pymoca) without the named-argument patch is never reused."""
    source = "model M Real w; equation der(w) = homotopy(actual = w, simplified = 0); end M;"
    tree = pymoca.parser.parse(source, model_cache_folder=tmp_path)
    operands = tree.classes["M"].equations[0].right.operands
    assert len(operands) == 2
    assert any(path.name == pymoca_compat._PARSER_CACHE_DB for path in tmp_path.iterdir())


def test_nested_for_equations_are_unrolled():
    """pymoca refuses nested for loops ('variables [i] are free')."""
    source = ("model M parameter Integer n = 2; Real q[n, 3]; equation for i in 1:n loop for j in 1:3 loop "
              "der(q[i, j]) = -(i + 10*j)*q[i, j]; end for; end for; end M;")
    values = {f"q[{i},{j}]": 1.0 for i in (1, 2) for j in (1, 2, 3)}
    values.update({f"der(q[{i},{j}])": 0.0 for i in (1, 2) for j in (1, 2, 3)})
    dae = generate_model(pymoca.parser.parse(source), "M", {"check_balanced": False, "expand_vectors": True})
    symbols = [v.symbol for group in (dae.states, dae.der_states) for v in group]
    residual = ca.Function("r", symbols, [ca.vertcat(*dae.equations)])
    terms = sorted(float(r) for r in ca.vertsplit(residual(*[values[s.name()] for s in symbols])))
    assert terms == sorted(i + 10 * j for i in (1, 2) for j in (1, 2, 3))


def test_size_is_the_declared_dimension():
    source = "model M Real x[3]; Real w; equation der(x) = -x; der(w) = size(x, 1); end M;"
    dae = generate_model(pymoca.parser.parse(source), "M", {"check_balanced": False, "expand_vectors": True})
    assert "(der(w)-3)" in [str(e) for e in dae.equations]


@pytest.mark.parametrize("declaration, product, expected", [("Real y", "v*w", [1 * 4 + 2 * 5]),
                                                             ("Real y[2]", "v*A", [1 + 2 * 3, 2 + 2 * 4])])
def test_vector_products(declaration, product, expected):
    """v*w is the scalar product, v*A the vector A'v (pymoca made 2x1 * 2x1 matrix products)."""
    source = ("model M constant Real v[2] = {1, 2}; constant Real w[2] = {4, 5}; "
              f"constant Real A[2, 2] = [1, 2; 3, 4]; {declaration}; equation y = {product}; end M;")
    dae = generate_model(pymoca.parser.parse(source), "M", {"check_balanced": False, "expand_vectors": True})
    y = [v.symbol for v in dae.alg_states]
    constants = [c.symbol for c in dae.constants]
    residual = ca.Function("r", y + constants, [ca.vertcat(*dae.equations)])
    solution = -residual(*[0.0] * len(y), *[c.value for c in dae.constants])
    assert [float(value) for value in ca.vertsplit(solution)] == expected


@pytest.mark.parametrize("right_hand_side, expected", [
    ("{g, 2*g}", [3.0, 6.0]),
    ("2*{g, -1}", [6.0, -2.0]),  # an array in arithmetic: a CasADi vector, not a Python list
    ("{{g, 1}, {2, 2*g}}*{1, 10}", [3.0 + 10.0, 2.0 + 60.0]),  # rows of names: a matrix
])
def test_names_in_an_array(right_hand_side, expected):
    """pymoca looked an array's elements up among the nodes it had translated, where names are not
    (a bare KeyError 'g')."""
    source = f"model M parameter Real g; Real w[2]; equation der(w) = {right_hand_side}; end M;"
    assert residual_at(source, w=[0.0, 0.0], g=3.0, **{"der(w)": [0.0, 0.0]}) == [-e for e in expected]
