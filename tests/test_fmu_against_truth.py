"""The plant FMUs against the independent first-principles truth (validation.truth: sympy Lagrange
equations from the mass positions, integrated by scipy's DOP853 at rtol = atol = 1e-12)."""
import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from fmu.linearise import linearise
from validation import truth

STATES = truth.STATE_NAMES  # the suite's state order, SI units
OTHER_PARAMETERS = dict(m1=2.0, m2=0.5, m3=0.8, l1=0.7, l2=1.3, g=9.81)
LARGE_ANGLES = [0.2, 0.8, -0.5, 0.3, 0.0, 1.0]
INTEGRATOR_TOLERANCE = 1e-10
# Observed max errors over 3 s with tolerance 1e-10 are about 2e-7 (CS, embedded DOPRI5) and 1e-5
# (ME through fmpy's CVode, whose local error control is looser); the unstable upright dynamics
# amplify local errors by up to exp(6.8 t). The bounds leave a factor 5-10 of margin.
TRAJECTORY_TOLERANCE = {"CoSimulation": 2e-6, "ModelExchange": 1e-4}

CONFIGURATIONS = ["inverted", "gantry"]
VERSIONS = [2, 3]


@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("configuration", CONFIGURATIONS)
def test_fmu_passes_fmpy_validation(plant_fmus, configuration, version):
    assert validate_fmu(str(plant_fmus[configuration, version])) == []


@pytest.mark.parametrize("fmi_type", ["ModelExchange", "CoSimulation"])
@pytest.mark.parametrize("parameters", [{}, OTHER_PARAMETERS], ids=["default", "other"])
@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("configuration", CONFIGURATIONS)
def test_trajectory_matches_reference_integration(plant_fmus, configuration, version, parameters, fmi_type):
    t = np.linspace(0.0, 3.0, 301)
    p = truth.PlantParameters(configuration=configuration, **parameters)
    reference = truth.simulate(p, LARGE_ANGLES, t)
    result = simulate_fmu(
        str(plant_fmus[configuration, version]), fmi_type=fmi_type, stop_time=3.0, output_interval=0.01,
        relative_tolerance=INTEGRATOR_TOLERANCE, start_values={**parameters, **dict(zip(STATES, LARGE_ANGLES))},
    )
    simulated = np.column_stack([result[name] for name in STATES])
    np.testing.assert_allclose(result["time"], t, atol=1e-12)
    np.testing.assert_allclose(simulated, reference, rtol=0, atol=TRAJECTORY_TOLERANCE[fmi_type])


def test_forced_trajectory_matches_reference(plant_fmus):
    """Constant inputs F, T1, T2 enter as the generalised forces of x, theta1, theta2."""
    inputs = np.array([1.5, -0.4, 0.25])
    t = np.linspace(0.0, 2.0, 201)
    p = truth.PlantParameters()
    reference = truth.simulate(p, [0, 0.1, 0, 0, 0, 0], t, inputs=inputs)
    result = simulate_fmu(
        str(plant_fmus["inverted", 2]), fmi_type="CoSimulation", stop_time=2.0, output_interval=0.01,
        relative_tolerance=INTEGRATOR_TOLERANCE, start_values={"theta1": 0.1, "F": 1.5, "T1": -0.4, "T2": 0.25},
    )
    simulated = np.column_stack([result[name] for name in STATES])
    np.testing.assert_allclose(simulated, reference, rtol=0, atol=TRAJECTORY_TOLERANCE["CoSimulation"])


@pytest.mark.parametrize("method", ["directional", "finite-differences"])
@pytest.mark.parametrize("parameters", [{}, OTHER_PARAMETERS], ids=["default", "other"])
@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("configuration", CONFIGURATIONS)
def test_linearisation_matches_truth(plant_fmus, configuration, version, parameters, method):
    expected_a, expected_b = truth.linearisation(truth.PlantParameters(configuration=configuration, **parameters))
    lin = linearise(plant_fmus[configuration, version], parameters=parameters, method=method)
    assert lin.state_names == list(STATES) and lin.input_names == ["F", "T1", "T2"]
    # 1e-8 relative to the largest entry: exact Jacobians agree to round-off; central differences
    # with step 1e-6 have truncation ~1e-12 and round-off ~1e-10.
    np.testing.assert_allclose(lin.A, expected_a, rtol=1e-8, atol=1e-8 * np.abs(expected_a).max())
    np.testing.assert_allclose(lin.B, expected_b, rtol=1e-8, atol=1e-8 * np.abs(expected_b).max())


def test_eigenvalues_match_the_derivations_matlab_values(plant_fmus):
    """The derivation prints 0, 0, +-6.8099, +-3.5250 (inverted) and 0, 0, +-6.8099i, +-3.5250i (gantry)."""
    printed = np.array([6.8099, 3.5250])
    inverted = np.linalg.eigvals(linearise(plant_fmus["inverted", 2]).A)
    gantry = np.linalg.eigvals(linearise(plant_fmus["gantry", 2]).A)
    expected_inverted = np.sort(np.concatenate([[0, 0], printed, -printed]))
    np.testing.assert_array_equal(np.round(np.sort(inverted.real), 4), expected_inverted)
    # 1e-12: the zero eigenvalues come out exactly 0 (the x column of A is exactly zero, so no
    # Jordan-block splitting), and the others are real (imaginary) to rounding
    np.testing.assert_allclose(inverted.imag, 0, atol=1e-12)
    np.testing.assert_allclose(gantry.real, 0, atol=1e-12)
    np.testing.assert_array_equal(np.round(np.sort(gantry.imag), 4), expected_inverted)


@pytest.mark.parametrize("configuration", CONFIGURATIONS)
def test_unforced_energy_is_conserved_to_the_integrator_tolerance(plant_fmus, configuration):
    tolerance = 1e-9
    result = simulate_fmu(
        str(plant_fmus[configuration, 3]), fmi_type="CoSimulation", stop_time=10.0, output_interval=0.01,
        relative_tolerance=tolerance, start_values=dict(zip(STATES, LARGE_ANGLES)),
    )
    energy = result["totalEnergy"]
    scale = np.abs(result["kineticEnergy"]).max() + np.abs(result["potentialEnergy"]).max()
    # ~1000 steps of local error ~tol each, unstable growth aside: drift below 100 tol of the energy scale
    assert np.abs(energy - energy[0]).max() <= 100 * tolerance * scale


def test_outputs_match_truth_positions_and_energies(plant_fmus):
    state = [0.3, 0.7, -1.1, 0.5, -0.2, 0.9]
    p = truth.PlantParameters(configuration="gantry", **OTHER_PARAMETERS)
    result = simulate_fmu(
        str(plant_fmus["gantry", 2]), fmi_type="CoSimulation", stop_time=0.01, output_interval=0.01,
        start_values={**OTHER_PARAMETERS, **dict(zip(STATES, state))},
    )
    positions = truth.mass_positions(state, p)
    kinetic, potential, total = truth.energies(state, p)
    for name, value in positions.items():
        assert result[name][0] == pytest.approx(value, abs=1e-12), name
    assert result["kineticEnergy"][0] == pytest.approx(kinetic, rel=1e-12)
    assert result["potentialEnergy"][0] == pytest.approx(potential, rel=1e-12)
    assert result["totalEnergy"][0] == pytest.approx(total, rel=1e-12)
