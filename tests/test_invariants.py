"""Linearisation invariants ignore state order, names and coordinates, and catch a changed system."""
import numpy as np
import pytest

from fmu.linearise import Linearisation, linearise
from validation.invariants import compare_invariants, invariants
from validation.records import Verdict


def failures(records):
    return [r for r in records if r.verdict is not Verdict.PASS]


@pytest.fixture(scope="module")
def plant_linearisation(plant_fmus):
    return linearise(plant_fmus["inverted", 2])


def transformed(lin: Linearisation, seed: int) -> Linearisation:
    """The same system in other state coordinates x' = T x, states renamed and shuffled."""
    rng = np.random.default_rng(seed)
    n = lin.A.shape[0]
    T = rng.normal(size=(n, n)) + n * np.eye(n)
    T_inv = np.linalg.inv(T)
    return Linearisation(A=T @ lin.A @ T_inv, B=T @ lin.B, C=lin.C @ T_inv, D=lin.D,
                         state_names=[f"z{i}" for i in range(n)], input_names=lin.input_names,
                         output_names=lin.output_names, method=lin.method)


def test_invariants_do_not_depend_on_state_coordinates(plant_linearisation):
    reference = invariants(plant_linearisation)
    records = compare_invariants(reference, invariants(transformed(plant_linearisation, seed=3)))
    assert records and not failures(records)


def test_outputs_are_matched_by_name_not_position(plant_linearisation):
    lin = plant_linearisation
    order = np.random.default_rng(1).permutation(len(lin.output_names))
    shuffled = Linearisation(A=lin.A, B=lin.B, C=lin.C[order], D=lin.D[order], state_names=lin.state_names,
                             input_names=lin.input_names, output_names=[f"fmu.{lin.output_names[i]}" for i in order],
                             method=lin.method)
    rename = {f"fmu.{name}": name for name in lin.output_names}
    assert not failures(compare_invariants(invariants(lin), invariants(shuffled, rename=rename)))


def test_a_changed_cart_mass_moves_the_poles(plant_fmus, plant_linearisation):
    heavier = linearise(plant_fmus["inverted", 2], parameters={"m1": 1.1})
    bad = failures(compare_invariants(invariants(plant_linearisation), invariants(heavier)))
    assert any(r.stage == "equivalence:eigenvalues" for r in bad)
    assert any(r.element == "theta1/F" and r.stage == "equivalence:markov" for r in bad)


def test_a_missing_output_is_an_error_not_a_pass(plant_linearisation):
    full = invariants(plant_linearisation)
    partial = invariants(plant_linearisation, output_names=["x", "theta1"])
    records = compare_invariants(full, partial)
    missing = [r for r in records if r.verdict is Verdict.ERROR]
    assert missing and all("missing from the second" in r.message for r in missing)


def test_a_small_error_in_the_input_matrix_fails_the_low_markov_parameters(plant_linearisation):
    """B[v, F] (the cart's response to the force, 1 / total mass at the equilibrium) 1e-4 too
    large: eigenvalues unchanged, but CB and every later term move by 1e-4 relative, 100 times
    the tolerance, while C A^11 B is 1e8 times larger than CB."""
    lin = plant_linearisation
    wrong_b = lin.B.copy()
    wrong_b[lin.state_names.index("v"), lin.input_names.index("F")] *= 1 + 1e-4
    wrong = Linearisation(A=lin.A, B=wrong_b, C=lin.C, D=lin.D, state_names=lin.state_names,
                          input_names=lin.input_names, output_names=lin.output_names, method=lin.method)
    bad = failures(compare_invariants(invariants(lin), invariants(wrong)))
    assert not [r for r in bad if r.stage == "equivalence:eigenvalues"]
    markov = [r for r in bad if r.stage == "equivalence:markov"]
    assert any(r.element == "v/F" and "C A^0 B" in r.message for r in markov), markov
