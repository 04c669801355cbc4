"""Index reduction (fmu.index_reduction): component models with constraints between declared states."""
import shutil
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

from fmu.build import build_package
from fmu.errors import UnsupportedModelError
from fmu.frontend import load_package
from fmu.symbolic import explicit_model
from model_files import write_model

PACKAGE = Path(__file__).resolve().parent / "modelica" / "EventsAndIndex"
# Built once, then reused while the source and the exporter are unchanged (content hash).
FMU_DIR = Path(__file__).resolve().parents[1] / "build" / "test-fmus-events-and-index"
MODELS = ["EventsAndIndex.TranslationalOscillator", "EventsAndIndex.BeadOnParabola", "EventsAndIndex.CartesianPendulum"]
INTERFACES = [(2, "ModelExchange"), (2, "CoSimulation"), (3, "ModelExchange"), (3, "CoSimulation")]


@pytest.fixture(scope="module")
def fmus() -> dict:
    """{(short model name, FMI version): Path}."""
    return {(b.model_name.split(".")[-1], b.fmi_version): b.path for b in build_package(PACKAGE, FMU_DIR, MODELS)}


def simulate(path: Path, interface: str, stop_time: float) -> np.ndarray:
    return simulate_fmu(str(path), fmi_type=interface, stop_time=stop_time, output_interval=0.01,
                        relative_tolerance=1e-10)


@pytest.mark.parametrize("version, interface", INTERFACES)
def test_translational_oscillator_from_connectors_matches_its_equations_of_motion(fmus, version, interface):
    """Wall, spring, mass 1, spring and damper (v_rel = der(s_rel)) in parallel, mass 2.

    Newton's second law for the two masses, written here by hand, integrated by scipy:
    m1 a1 = -c1 (s1 - L1) + c2 (s2 - s1 - L2) + d (v2 - v1),
    m2 a2 = -c2 (s2 - s1 - L2) - d (v2 - v1).
    """
    path = fmus[("TranslationalOscillator", version)]
    assert validate_fmu(str(path)) == []
    m1, m2, c1, c2, d, rest1, rest2 = 1.0, 2.0, 3.0, 2.0, 0.5, 1.0, 1.0

    def newton(t, y):
        s1, s2, v1, v2 = y
        coupling = c2 * (s2 - s1 - rest2) + d * (v2 - v1)
        return [v1, v2, (-c1 * (s1 - rest1) + coupling) / m1, -coupling / m2]

    result = simulate(path, interface, 10.0)
    reference = solve_ivp(newton, (0, 10), [1.5, 2.0, 0.0, 0.3], t_eval=result["time"], rtol=1e-12, atol=1e-12)
    # CVode (ME) and the embedded Dormand-Prince (CS), both at rtol 1e-10, over 10 s of a
    # motion of amplitude ~1 m: 1e-7 m leaves room for the accumulated local errors
    np.testing.assert_allclose(result["x1"], reference.y[0], atol=1e-7)
    np.testing.assert_allclose(result["x2"], reference.y[1], atol=1e-7)


def test_state_selection_follows_state_select():
    """The masses prefer their own position and velocity as states, so the damper's declared
    state s_rel becomes algebraic (its derivative is the dummy)."""
    package = load_package(PACKAGE)
    model = explicit_model(package, "EventsAndIndex.TranslationalOscillator")
    assert [v.name for v in model.states] == ["mass1.s", "mass2.s", "mass1.v", "mass2.v"]
    assert "damper.s_rel" in [v.name for v in model.algebraics]


def test_state_select_always_keeps_the_relative_position(tmp_path):
    """With s_rel at stateSelect = always, a mass position's derivative becomes the dummy instead."""
    source = (PACKAGE / "TranslationalOscillator.mo").read_text()
    variant = tmp_path / "EventsAndIndex"
    shutil.copytree(PACKAGE, variant)
    (variant / "TranslationalOscillator.mo").write_text(source.replace(
        'Translational.Damper damper(d = 0.5)', 'Translational.Damper damper(d = 0.5, s_rel(stateSelect = StateSelect.always))'))
    model = explicit_model(load_package(variant), "EventsAndIndex.TranslationalOscillator")
    states = [v.name for v in model.states]
    assert "damper.s_rel" in states and len(states) == 4
    assert ("mass1.s" in states) != ("mass2.s" in states)  # one position is now determined by s_rel


@pytest.mark.parametrize("version, interface", INTERFACES)
def test_bead_on_a_wire_with_a_constraint_force_matches_the_generalised_coordinate(fmus, version, interface):
    """The bead in Cartesian coordinates (x, y, the multiplier lambda; index 3) needs dummy
    derivatives for y; Lagrange's equation in the single coordinate x, derived here by hand
    from T = m/2 (1 + 4 a^2 x^2) x'^2 and V = m g a x^2, is the reference:
    (1 + 4 a^2 x^2) x'' + 4 a^2 x x'^2 + 2 a g x = 0."""
    path = fmus[("BeadOnParabola", version)]
    assert validate_fmu(str(path)) == []
    states = [v.name for v in read_model_description(str(path)).modelVariables if v.derivative is not None]
    assert {s.replace("der(", "").rstrip(")") for s in states} == {"x", "vx"}
    a, g = 0.8, 9.81

    def lagrange(t, y):
        x, vx = y
        return [vx, -(4 * a**2 * x * vx**2 + 2 * a * g * x) / (1 + 4 * a**2 * x**2)]

    result = simulate(path, interface, 5.0)
    reference = solve_ivp(lagrange, (0, 5), [1.0, 0.0], t_eval=result["time"], rtol=1e-12, atol=1e-12)
    # both integrators at rtol 1e-10 over a few oscillations of amplitude 1 m
    np.testing.assert_allclose(result["x"], reference.y[0], atol=1e-7)
    # the dummy y stays on the wire exactly: it is computed from the constraint, not integrated
    np.testing.assert_allclose(result["y"], a * result["x"] ** 2, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("version, interface", INTERFACES)
def test_pendulum_in_cartesian_coordinates_matches_the_angle_formulation(fmus, version, interface):
    """x^2 + y^2 = L^2 with the rod force as multiplier (index 3): x stays a state (stateSelect
    prefer), y is a dummy found by Newton from the constraint (the lower branch, from its start
    value); the reference is phi'' = -g/L sin(phi) from 30 degrees, x = L sin(phi), y = -L cos(phi)."""
    path = fmus[("CartesianPendulum", version)]
    assert validate_fmu(str(path)) == []
    states = [v.name for v in read_model_description(str(path)).modelVariables if v.derivative is not None]
    assert {s.replace("der(", "").rstrip(")") for s in states} == {"x", "vx"}
    length, g = 1.5, 9.81

    def angle(t, y):
        return [y[1], -g / length * np.sin(y[0])]

    result = simulate(path, interface, 5.0)
    reference = solve_ivp(angle, (0, 5), [np.arcsin(0.75 / length), 0.0], t_eval=result["time"], rtol=1e-12,
                          atol=1e-12)
    # both integrators at rtol 1e-10 over two periods of a 0.75 m swing
    np.testing.assert_allclose(result["x"], length * np.sin(reference.y[0]), atol=1e-7)
    np.testing.assert_allclose(result["y"], -length * np.cos(reference.y[0]), atol=1e-7)


def test_structurally_singular_names_the_over_and_under_determined_variables(tmp_path):
    """A mass whose motion is fixed twice while the two forces on it are left free: the message
    names the three equations on s and v and the forces f and g (the Dulmage-Mendelsohn parts),
    whatever a maximum matching happened to leave unmatched."""
    folder = write_model(tmp_path, "model Broken\n  Real s(start = 1);\n  Real v;\n  Real f;\n  Real g;\nequation\n"
                                   "  v = der(s);\n  der(v) = f + g;\n  s = 1;\n  s = 2*v;\nend Broken;\n")
    with pytest.raises(UnsupportedModelError, match=r"Broken: structurally singular: equations #1 .*; #3 .*; #4 .* "
                                                    r"over-determine s, v \(3 equations for 2 unknowns\); f, g "
                                                    r"under-determined \(2 unknowns in 1 equations: #2 "):
        explicit_model(load_package(folder), "Broken")


def test_a_constraint_on_an_input_is_refused_naming_the_equation(tmp_path):
    folder = write_model(tmp_path, "model Broken\n  input Real u;\n  Real x(start = 0);\n  Real y;\nequation\n"
                                   "  der(x) = y;\n  x = u;\nend Broken;\n")
    with pytest.raises(UnsupportedModelError, match=r"must differentiate #2 \[\(x-u\) = 0\], which uses input 'u'"):
        explicit_model(load_package(folder), "Broken")
