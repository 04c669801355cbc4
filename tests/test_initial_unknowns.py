"""Initialization Mode of the compiler's FMUs: the initial unknowns computed on demand from the
values set so far, and their directional and adjoint derivatives with respect to every known
(tunable parameters, exact start values) through calculated parameters, start expressions,
initial equations and nonlinear loops — each entry against central differences of the FMU
itself and against sympy on the model written out by hand, and the declared InitialUnknowns
dependencies against the entries that are not zero."""
from dataclasses import dataclass

import numpy as np
import pytest
import sympy as sp

from test_fmu_wrapper import Plant
from test_modelica_compiler import compiler_fmus  # noqa: F401 (the fixture)

VERSIONS = [2, 3]


@dataclass(frozen=True)
class HandModel:
    """A test model's initial unknowns written out by hand in sympy, independent of the compiler.

    ``implicit`` are the variables that equations define only implicitly (initial equations,
    algebraic loops), with a first guess each; ``equations`` (each = 0) define them; ``unknowns``
    gives every InitialUnknown of the FMU as an expression of the knowns and the implicit ones.
    """

    knowns: dict[str, float]  # every known of Initialization Mode, at the values the test sets
    implicit: dict[str, float]
    equations: list[sp.Expr]
    unknowns: dict[str, sp.Expr]

    def _symbols(self, names):
        return [sp.Symbol(name) for name in names]

    def solution(self) -> dict[sp.Symbol, float]:
        """The knowns and the implicit variables at the knowns, by sympy's Newton (30 digits)."""
        point = {sp.Symbol(k): v for k, v in self.knowns.items()}
        if not self.implicit:
            return point
        equations = [e.subs(point) for e in self.equations]
        root = sp.nsolve(equations, self._symbols(self.implicit), list(self.implicit.values()), prec=30)
        return {**point, **dict(zip(self._symbols(self.implicit), [float(r) for r in root]))}

    def jacobian(self, unknowns: list[str], knowns: list[str]) -> np.ndarray:
        """d unknowns/d knowns at the solution: the implicit variables by implicit differentiation,
        dv/dk = -(dR/dv)^-1 dR/dk, from sympy's exact partial derivatives."""
        at = self.solution()
        k, v = self._symbols(knowns), self._symbols(self.implicit)
        expressions = sp.Matrix([self.unknowns[name] for name in unknowns])
        total = expressions.jacobian(k)
        if v:
            residual = sp.Matrix(self.equations)
            implicit_sensitivity = -residual.jacobian(v).inv() * residual.jacobian(k)
            total = total + expressions.jacobian(v) * implicit_sensitivity
        return np.array(total.subs(at).evalf(30), dtype=float)

    def values(self, unknowns: list[str]) -> np.ndarray:
        at = self.solution()
        return np.array([float(self.unknowns[name].subs(at).evalf(30)) for name in unknowns])


S = sp.Symbol
#: Every test model with derived parameters, start expressions, initial equations or a loop, at
#: knowns away from their defaults (so that a value kept from the defaults shows).
HAND_MODELS = {
    "DerivedParameters": HandModel(
        knowns={"g": 9.7, "L": 1.3, "phi0": 0.25, "w": 0.4}, implicit={}, equations=[],
        unknowns={"w0": sp.sqrt(S("g") / S("L")), "phi": 2 * S("phi0"), "der(phi)": S("w"),
                  "der(w)": -S("g") / S("L") * sp.sin(2 * S("phi0"))}),
    "InitialEquations": HandModel(  # x^3 + x = 30 and e = x + v fixed at 1
        knowns={"k": 2.5}, implicit={"x": 1.0, "v": 0.0},
        equations=[S("x")**3 + S("x") - 30, S("x") + S("v") - 1],
        unknowns={"x": S("x"), "v": S("v"), "der(x)": S("v"), "der(v)": -S("k") * S("x"), "e": S("x") + S("v")}),
    "SteadyState": HandModel(  # der(x) = u - x^3 = 0, der(y) = x - y = 0
        knowns={"u": 3.0}, implicit={"x": 1.0, "y": 1.0},
        equations=[S("u") - S("x")**3, S("x") - S("y")],
        unknowns={"x": S("x"), "y": S("y"), "der(x)": S("u") - S("x")**3, "der(y)": S("x") - S("y")}),
    "NonlinearLoop": HandModel(  # Kepler's equation z - e sin(z) = x
        knowns={"e": 0.6, "x": 0.8}, implicit={"z": 1.0},
        equations=[S("z") - S("e") * sp.sin(S("z")) - S("x")],
        unknowns={"der(x)": -S("z") / 2, "y": S("z")**2}),
    "InitialGuess": HandModel(  # x^2 = u, Newton from x = 1
        knowns={"u": 2.25}, implicit={"x": 1.0}, equations=[S("x")**2 - S("u")],
        unknowns={"x": S("x"), "der(x)": -S("x")}),
    "InitialSensitivities": HandModel(
        knowns={"a": 1.2, "b": 0.7, "x1": 0.4}, implicit={"x3": 1.0, "z": 0.5},
        equations=[S("x3")**3 + (S("a") * S("b") + 1) * S("x3") - S("x1") - (S("a") + S("b")),
                   S("z") + S("b") * sp.sin(S("z")) - S("x3")],
        unknowns={"c": S("a") * S("b") + 1, "x2": S("a") + S("b"), "x3": S("x3"), "der(x1)": S("x3") - S("x1"),
                  "der(x2)": -S("b") * (S("a") + S("b")), "der(x3)": -S("z"),
                  "y": S("z") * (S("a") + S("b")) + S("a") * S("b") + 1}),
}


def in_initialization_mode(path, version, knowns: dict[str, float]) -> Plant:
    """An instance in Initialization Mode, ``knowns`` set there (getters then see them at once)."""
    plant = Plant(path, version)
    if version == 2:
        plant.fmu.setupExperiment(startTime=0.0)
        plant.fmu.enterInitializationMode()
    else:
        plant.fmu.enterInitializationMode(startTime=0.0)
    plant.set(**knowns)
    return plant


def initialization_knowns(description) -> list[str]:
    """What the standard lets InitialUnknowns depend on: tunable parameters, inputs and the states
    with initial = "exact" (FMI 2.0 3.2.3 / FMI 3.0 2.4.8), from the model description."""
    states = {d.variable.derivative.name for d in description.derivatives}
    return [v.name for v in description.modelVariables
            if v.causality in ("parameter", "input") or (v.name in states and v.initial in ("exact", None))]


def declared_initial_unknowns(description) -> dict[str, list[str]]:
    return {u.variable.name: [d.name for d in u.dependencies] for u in description.initialUnknowns}


def test_every_known_and_initial_unknown_is_in_a_hand_model(compiler_fmus):
    """The hand models cover the FMUs' InitialUnknowns and knowns exactly: none left untested."""
    for name, hand in HAND_MODELS.items():
        description = Plant(compiler_fmus[(name, 2)], 2).description
        assert sorted(declared_initial_unknowns(description)) == sorted(hand.unknowns), name
        assert sorted(initialization_knowns(description)) == sorted(hand.knowns), name


@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("name", sorted(HAND_MODELS))
def test_initial_unknowns_follow_every_setter_in_initialization_mode(compiler_fmus, name, version):
    """After each setter the getters give the initial unknowns of the values set so far (Newton
    converges to 1e-12 in residual: 1e-10 bounds the error of the values of order 1 to 10)."""
    hand = HAND_MODELS[name]
    plant = in_initialization_mode(compiler_fmus[(name, version)], version, hand.knowns)
    unknowns = sorted(hand.unknowns)
    np.testing.assert_allclose(plant.get(*unknowns), hand.values(unknowns), rtol=1e-10, atol=1e-10)
    plant.fmu.exitInitializationMode()
    np.testing.assert_allclose(plant.get(*unknowns), hand.values(unknowns), rtol=1e-10, atol=1e-10)
    plant.fmu.freeInstance()


@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_a_start_expression_is_recomputed_after_each_setter(compiler_fmus, version):
    """phi(start = 2*phi0) in Initialization Mode: 0.6 after phi0 = 0.3, 0.2 after phi0 = 0.1, and
    der(w) = -g/L sin(phi) with it; exitInitializationMode keeps the last one."""
    plant = in_initialization_mode(compiler_fmus[("DerivedParameters", version)], version, {"phi0": 0.3})
    assert plant.get("phi")[0] == pytest.approx(0.6, abs=1e-15)
    assert plant.get("der(w)")[0] == pytest.approx(-9.81 / 2 * np.sin(0.6), rel=1e-14)
    plant.set(phi0=0.1, L=1.0)
    assert plant.get("phi")[0] == pytest.approx(0.2, abs=1e-15)
    assert plant.get("w0")[0] == pytest.approx(np.sqrt(9.81), rel=1e-15)
    plant.fmu.exitInitializationMode()
    assert plant.get("phi")[0] == pytest.approx(0.2, abs=1e-15)
    plant.fmu.freeInstance()


@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_the_initialisation_starts_from_the_values_set_not_from_earlier_reads(compiler_fmus, version):
    """Reading an initial unknown solves the initial equations, but the next solution starts again
    from the start values set: the same knowns give the same bits, however often one reads."""
    path = compiler_fmus[("SteadyState", version)]
    fresh = in_initialization_mode(path, version, {"u": 8.0})
    read_often = in_initialization_mode(path, version, {"u": 0.5})
    read_often.get("x")
    read_often.set(u=8.0)
    assert read_often.get("x")[0] == fresh.get("x")[0] == pytest.approx(2.0, rel=1e-12)
    fresh.fmu.freeInstance()
    read_often.fmu.freeInstance()


@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_a_state_taken_in_initialization_mode_keeps_the_start_values_set(compiler_fmus, version):
    """x^2 = u solved from the start value set: -2 from x = -1, +2 from x = 1. An FMU state taken
    in Initialization Mode holds the start value set, not only the solution read: restored, here
    and serialised into another instance, the initialisation solves from it again."""
    path = compiler_fmus[("InitialGuess", version)]
    plant = in_initialization_mode(path, version, {"x": -1.0})
    assert plant.get("x")[0] == pytest.approx(-2.0, rel=1e-12)
    state = plant.get_state()
    serialised = plant.serialize(state)
    plant.set(x=1.0)
    assert plant.get("x")[0] == pytest.approx(2.0, rel=1e-12)
    plant.set_state(state)
    plant.set(u=9.0)  # solved again, from the restored start value
    assert plant.get("x")[0] == pytest.approx(-3.0, rel=1e-12)
    other = in_initialization_mode(path, version, {})
    other.set_state(other.deserialize(serialised))
    other.set(u=9.0)
    assert other.get("x")[0] == pytest.approx(-3.0, rel=1e-12)
    plant.fmu.freeInstance()
    other.fmu.freeInstance()


def fmu_jacobian(plant: Plant, unknowns: list[str], knowns: list[str]) -> np.ndarray:
    """The FMU's d unknowns/d knowns, one directional derivative per known."""
    return np.column_stack([plant.directional_derivative(unknowns, knowns, seed) for seed in np.eye(len(knowns))])


def central_differences(plant: Plant, unknowns: list[str], knowns: list[str]) -> np.ndarray:
    """d unknowns/d knowns by central differences of the FMU's own getters in Initialization Mode."""
    columns = []
    for known in knowns:
        value = plant.get(known)[0]
        h = 1e-5 * max(1.0, abs(value))
        plant.set(**{known: value + h})
        upper = plant.get(*unknowns)
        plant.set(**{known: value - h})
        lower = plant.get(*unknowns)
        plant.set(**{known: value})
        columns.append((upper - lower) / (2 * h))
    return np.column_stack(columns)


@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("name", sorted(HAND_MODELS))
def test_initialization_mode_derivatives_are_exact_and_declared_exactly(compiler_fmus, name, version):
    """Every InitialUnknown with respect to every known of Initialization Mode."""
    hand = HAND_MODELS[name]
    plant = in_initialization_mode(compiler_fmus[(name, version)], version, hand.knowns)
    unknowns, knowns = sorted(hand.unknowns), sorted(hand.knowns)
    exact = fmu_jacobian(plant, unknowns, knowns)
    truth = hand.jacobian(unknowns, knowns)
    # both exact, at Newton solutions within ~1e-12 of each other; entries of order 1 to 10
    np.testing.assert_allclose(exact, truth, rtol=1e-9, atol=1e-10)
    # central differences: truncation ~h^2 f''' ~ 1e-10, rounding ~eps |f| / h ~ 1e-10, and the
    # Newton solutions of the perturbed problems within 1e-12 / h ~ 1e-7 of each other
    np.testing.assert_allclose(exact, central_differences(plant, unknowns, knowns), rtol=1e-6, atol=1e-6)
    # declared exactly: the entries that are not zero at this generic point, and no other; a true
    # dependency vanishes here only by coincidence, which 1e-12 (against entries of order 0.1 to 10)
    # does not mistake for one
    declared = declared_initial_unknowns(plant.description)
    for row, unknown in enumerate(unknowns):
        nonzero = [known for column, known in enumerate(knowns) if abs(truth[row, column]) > 1e-12]
        assert sorted(declared[unknown]) == nonzero, unknown
    if version == 3:  # the adjoint: seed on the unknowns, sensitivity on the knowns, J^T seed
        seed = np.linspace(0.5, 1.5, len(unknowns))
        adjoint = plant.fmu.getAdjointDerivative([plant.refs[u] for u in unknowns], [plant.refs[k] for k in knowns],
                                                 list(seed), nSensitivity=len(knowns))
        np.testing.assert_allclose(adjoint, truth.T @ seed, rtol=1e-9, atol=1e-10)
    plant.fmu.freeInstance()


@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_the_documented_derived_parameter_derivatives(compiler_fmus, version):
    """The numbers of issue 20 at the defaults g = 9.81, L = 2, phi0 = 0.2: d w0/d L = -0.55368
    (its finite differences), d phi/d phi0 = 2, d der(w)/d phi0 = -2 g/L cos(0.4) = -9.036."""
    plant = in_initialization_mode(compiler_fmus[("DerivedParameters", version)], version, {})
    assert plant.directional_derivative(["w0"], ["L"], [1.0])[0] == pytest.approx(-0.5 * np.sqrt(9.81 / 2) / 2,
                                                                                   rel=1e-14)
    assert plant.directional_derivative(["phi"], ["phi0"], [1.0])[0] == 2.0
    assert plant.directional_derivative(["der(w)"], ["phi0"], [1.0])[0] == pytest.approx(
        -2 * 9.81 / 2 * np.cos(0.4), rel=1e-14)
    plant.fmu.freeInstance()


@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_after_initialisation_the_states_are_the_knowns(compiler_fmus, version):
    """Outside Initialization Mode: d[der(x); y]/dx of InitialSensitivities through its loop
    z + b sin(z) = x3, against sympy (dz/dx3 = 1/(1 + b cos z)); the adjoint is its transpose."""
    hand = HAND_MODELS["InitialSensitivities"]
    plant = in_initialization_mode(compiler_fmus[("InitialSensitivities", version)], version, hand.knowns)
    plant.fmu.exitInitializationMode()
    states, unknowns = ["x1", "x2", "x3"], ["der(x1)", "der(x2)", "der(x3)", "y"]
    x1, x2, x3, z, b = (S(n) for n in ("x1", "x2", "x3", "z", "b"))
    continuous = HandModel(knowns={"x1": plant.get("x1")[0], "x2": plant.get("x2")[0], "x3": plant.get("x3")[0],
                                   "b": hand.knowns["b"]}, implicit={"z": 0.5},
                           equations=[z + b * sp.sin(z) - x3],
                           unknowns={"der(x1)": x3 - x1, "der(x2)": -b * x2, "der(x3)": -z,
                                     "y": z * x2 + hand.unknowns["c"].subs({S("a"): hand.knowns["a"], b: b})})
    truth = continuous.jacobian(unknowns, states)
    np.testing.assert_allclose(fmu_jacobian(plant, unknowns, states), truth, rtol=1e-9, atol=1e-10)
    if version == 3:
        seed = [1.0, -2.0, 0.5, 3.0]
        adjoint = plant.fmu.getAdjointDerivative([plant.refs[u] for u in unknowns], [plant.refs[k] for k in states],
                                                 seed, nSensitivity=len(states))
        np.testing.assert_allclose(adjoint, truth.T @ seed, rtol=1e-9, atol=1e-10)
    plant.fmu.freeInstance()
