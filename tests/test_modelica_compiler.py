"""The Modelica subset the compiler accepts: one model of tests/modelica/CompilerTests per feature,
each FMU (FMI 2 and 3, Model Exchange through fmpy's CVode and Co-Simulation through the FMU's
own integrator) against an independent reference: scipy's solve_ivp at rtol 1e-10 or a closed
form."""
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from fmpy import extract, instantiate_fmu, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from fmu.build import build_models
from fmu.errors import UnsupportedModelError
from fmu.frontend import load_package
from fmu.linearise import linearise
from fmu.symbolic import explicit_model
from model_files import write_model

REPO = Path(__file__).resolve().parents[1]
COMPILER_TESTS = Path(__file__).resolve().parent / "modelica" / "CompilerTests"
BUILD = REPO / "build" / "compiler-tests"
VERSIONS = [2, 3]
KINDS = ["ModelExchange", "CoSimulation"]
# fmpy's CVode and the FMU's Dormand-Prince, both asked for 1e-10, against solve_ivp at 1e-10 (and
# atol 1e-12) on smooth motions of order 1 over a few seconds: each stays within a few 1e-9; 1e-7
# leaves room for CVode's global error, which its local tolerance does not bound strictly.
TRAJECTORY_TOLERANCE = 1e-7


@pytest.fixture(scope="session")
def compiler_fmus() -> dict:
    """{(model, fmi_version): Path}, built once into build/compiler-tests and reused while the
    sources and exporter are unchanged; built in a child process, like the defective plants
    (pymoca's flattening has crashed in-process after many FMU binaries were loaded)."""
    script = ("import sys; from fmu.build import build_package; "
              "[print(b.model_name, b.fmi_version, b.path) for b in build_package(sys.argv[1], sys.argv[2])]")
    result = subprocess.run([sys.executable, "-c", script, str(COMPILER_TESTS), str(BUILD)], cwd=REPO,
                            capture_output=True, text=True, check=True)
    fmus = {}
    for line in result.stdout.splitlines():
        name, version, path = line.split(" ", 2)
        fmus[(name.split(".")[-1], int(version))] = Path(path)
    return fmus


def simulate(path: Path, kind: str, stop: float, start_values=None, output=None, interval=0.05):
    return simulate_fmu(str(path), fmi_type=kind, stop_time=stop, output_interval=interval,
                        relative_tolerance=1e-10, start_values=start_values or {}, output=output)


def reference(rhs, x0, times):
    """solve_ivp's solution at ``times`` (repeated at events, as fmpy records them), by its dense
    output (DOP853's interpolant keeps the integration's accuracy)."""
    solution = solve_ivp(rhs, (times[0], times[-1]), x0, rtol=1e-10, atol=1e-12, method="DOP853", dense_output=True)
    assert solution.success
    return solution.sol(times)


def variables(path: Path) -> dict:
    return {v.name: v for v in read_model_description(str(path)).modelVariables}


@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_every_compiler_test_fmu_passes_validation(compiler_fmus, version):
    for (name, fmi_version), path in compiler_fmus.items():
        if fmi_version == version:
            assert validate_fmu(str(path)) == [], name


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_division_in_the_right_hand_side(compiler_fmus, version, kind):
    """der(w) = -g/L*sin(phi) - d*w (pymoca 0.12 refused any '/')."""
    g, length, damping = 9.81, 1.5, 0.3
    result = simulate(compiler_fmus[("Division", version)], kind, 3.0, {"L": length})
    expected = reference(lambda t, y: [y[1], -g / length * np.sin(y[0]) - damping * y[1]], [0.5, 0.0], result["time"])
    np.testing.assert_allclose(result["phi"], expected[0], atol=TRAJECTORY_TOLERANCE)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_elementary_functions_min_max_abs_sign(compiler_fmus, version, kind):
    def rhs(t, state):
        y = state[0]
        return [-y**3 + 0.1 * (np.sin(y) + np.cos(y) + np.tan(y / 4) + np.arcsin(y / 4) + np.arccos(y / 4)
                               + np.arctan(y) + np.arctan2(y, 2) + np.sinh(y) + np.cosh(y) + np.tanh(y)
                               + np.exp(-y) + np.log(2 + y) + np.log10(2 + y) + np.sqrt(1 + y * y))
                - 0.2 * max(y, 0.1) + 0.1 * min(y, 0.2) + 0.05 * abs(y) * np.sign(y - 0.1)]

    result = simulate(compiler_fmus[("MathFunctions", version)], kind, 2.0)
    np.testing.assert_allclose(result["y"], reference(rhs, [0.3], result["time"])[0], atol=TRAJECTORY_TOLERANCE)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_if_expressions_if_equations_no_event_smooth_homotopy(compiler_fmus, version, kind):
    """friction = saturation of v (if-equation with elseif, noEvent, smooth), spring = 3x or x by
    the sign of x (if-expression inside homotopy, whose actual argument counts)."""
    def rhs(t, state):
        x, v = state
        friction = 1.0 if v > 1 else (v if v > -1 else -1.0)
        spring = 3 * x if x > 0 else x
        return [v, -friction - spring]

    result = simulate(compiler_fmus[("Conditionals", version)], kind, 4.0, output=["x", "friction"])
    expected = reference(rhs, [0.0, 2.0], result["time"])
    # the kinks of the saturation and the spring cost the integrators their order for a step;
    # their error control keeps the error of each step below the tolerance all the same
    np.testing.assert_allclose(result["x"], expected[0], atol=1e-6)
    velocity = expected[1]
    np.testing.assert_allclose(result["friction"], np.clip(velocity, -1, 1), atol=1e-6)


def co_simulate_until_rejected(path: Path, version: int, stop: float, step: float) -> tuple[float, str, list[str]]:
    """Step a Co-Simulation instance to ``stop``; return the time reached, how the last step ended
    ("ok", or the failing call's status) and the FMU's log."""
    log: list[str] = []
    description = read_model_description(str(path))
    fmu = instantiate_fmu(extract(str(path)), description, "CoSimulation",
                          logger=lambda *arguments: log.append(arguments[-1].decode()))
    if version == 2:
        fmu.setupExperiment(tolerance=1e-10, startTime=0.0)
        fmu.enterInitializationMode()
    else:
        fmu.enterInitializationMode(tolerance=1e-10, startTime=0.0)
    fmu.exitInitializationMode()
    time, outcome = 0.0, "ok"
    try:
        while time < stop - 1e-12:
            fmu.doStep(currentCommunicationPoint=time, communicationStepSize=step)
            time += step
    except FMICallException as error:
        outcome = {2: "discard"}.get(error.status, f"status {error.status}")
    fmu.terminate()
    fmu.freeInstance()
    return time, outcome, log


@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_failing_assertion_rejects_the_step_with_its_message(compiler_fmus, version):
    """der(x) = 1 from 0 with assert(x < 1.5): the step from 1.4 to 1.6 is rejected (Discard),
    the state stays at the last accepted time, and the log carries the assertion's message."""
    time, outcome, log = co_simulate_until_rejected(compiler_fmus[("Assertion", version)], version, 3.0, 0.2)
    assert outcome == "discard"
    assert time == pytest.approx(1.4)
    assert any("assertion failed" in line and "x exceeded its limit" in line for line in log), log


def test_failing_assertion_asks_the_master_to_terminate(compiler_fmus):
    """After the Discard of a failed assertion, fmi2GetBooleanStatus(fmi2Terminated) is true, so
    fmpy's simulate_fmu stops at the last accepted time: with false it retried the same step
    forever, recording a row each time. Run in a child process with a time limit: the defect hangs."""
    script = ("import sys; from fmpy import simulate_fmu; "
              "r = simulate_fmu(sys.argv[1], fmi_type='CoSimulation', stop_time=3.0, output_interval=0.2); "
              "print(len(r), r['time'][-1], r['x'][-1])")
    try:
        result = subprocess.run([sys.executable, "-c", script, str(compiler_fmus[("Assertion", 2)])],
                                capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        pytest.fail("fmpy's simulate_fmu kept retrying the step the assertion rejected")
    assert result.returncode == 0, result.stderr
    rows, last_time, last_x = result.stdout.splitlines()[-1].split()  # after the FMU's log lines
    # der(x) = 1 from 0 and assert(x < 1.5): rows at 0, 0.2, ..., 1.4, then the last accepted time again
    assert float(last_time) == pytest.approx(1.4, abs=1e-12)
    assert float(last_x) == pytest.approx(1.4, abs=1e-9)
    assert int(rows) <= 10


@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_failing_assertion_stops_model_exchange_with_its_message(compiler_fmus, version):
    log = []
    with pytest.raises(RuntimeError, match="CVode"):  # fmpy's CVode gives up on the rejected evaluation
        simulate_fmu(str(compiler_fmus[("Assertion", version)]), fmi_type="ModelExchange", stop_time=3.0,
                     logger=lambda *arguments: log.append(arguments[-1].decode()))
    assert any("x exceeded its limit" in line for line in log), log


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_derived_parameters_follow_the_tunable_ones(compiler_fmus, version, kind):
    """w0 = sqrt(g/L) (final) and phi(start = 2*phi0): with L and phi0 set before initialisation,
    both are recomputed, and the pendulum swings at the new frequency from the new angle."""
    length, phi0 = 1.0, 0.3
    path = compiler_fmus[("DerivedParameters", version)]
    result = simulate(path, kind, 3.0, {"L": length, "phi0": phi0}, output=["phi", "w0"])
    w0 = np.sqrt(9.81 / length)
    np.testing.assert_allclose(result["w0"], w0, rtol=1e-15)
    expected = reference(lambda t, y: [y[1], -w0**2 * np.sin(y[0])], [2 * phi0, 0.0], result["time"])
    np.testing.assert_allclose(result["phi"], expected[0], atol=TRAJECTORY_TOLERANCE)


def test_derived_parameters_in_the_model_description(compiler_fmus):
    for version in VERSIONS:
        declared = variables(compiler_fmus[("DerivedParameters", version)])
        assert declared["w0"].causality == "calculatedParameter"
        assert declared["w0"].initial == "calculated"
        assert declared["L"].causality == "parameter"
        assert declared["phi"].initial == "calculated"  # its start is an expression of phi0


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_initial_equation_and_fixed_algebraic(compiler_fmus, version, kind):
    """x^3 + x = 30 gives x(0) = 3; e = x + v fixed at 1 gives v(0) = -2; then x'' = -k x."""
    k = 2.0
    result = simulate(compiler_fmus[("InitialEquations", version)], kind, 3.0, {"k": k}, output=["x", "v", "e"])
    t, omega = result["time"], np.sqrt(k)
    x = 3 * np.cos(omega * t) - 2 / omega * np.sin(omega * t)
    np.testing.assert_allclose(result["x"], x, atol=TRAJECTORY_TOLERANCE)
    assert result["e"][0] == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_steady_state_initialisation(compiler_fmus, version, kind):
    """der(x) = u - x^3 = 0 and der(y) = x - y = 0 from x(start) = 1: x = y = u^(1/3) for all time."""
    u = 3.0
    result = simulate(compiler_fmus[("SteadyState", version)], kind, 1.0, {"u": u})
    np.testing.assert_allclose(result["x"], u ** (1 / 3), rtol=1e-12)
    np.testing.assert_allclose(result["y"], u ** (1 / 3), rtol=1e-12)


def test_states_solved_at_initialisation_are_approx_in_the_model_description(compiler_fmus):
    declared = variables(compiler_fmus[("SteadyState", 2)])
    assert declared["x"].initial == "approx" and float(declared["x"].start) == 1.0  # Newton's first guess


def compile_source(tmp_path: Path, source: str):
    """explicit_model of model M in a package T holding ``source``."""
    folder = tmp_path / "T"
    folder.mkdir()
    (folder / "package.mo").write_text(f"package T\n{source}\nend T;\n")
    return explicit_model(load_package(folder), "T.M")


def test_under_determined_initialisation_is_refused_naming_the_states(tmp_path):
    with pytest.raises(UnsupportedModelError, match=r"under-determined initialisation: 1 initial equations for 2 "
                                                    r"states without fixed=true; not determined: v"):
        compile_source(tmp_path, "model M Real x; Real v; initial equation x = 1; "
                                 "equation der(x) = v; der(v) = -x; end M;")


def test_over_determined_initialisation_is_refused_naming_the_equation(tmp_path):
    with pytest.raises(UnsupportedModelError, match=r"over-determined initialisation: 2 initial equations for 1 "
                                                    r"states without fixed=true; no state left for: \(x-3\) = 0 \(fixed=true on x\)"):
        compile_source(tmp_path, "model M Real x(start = 1, fixed = true); Real v; initial equation x = 3; v = 0; "
                                 "equation der(x) = v; der(v) = -x; end M;")


def test_a_start_value_depending_on_a_variable_is_refused(tmp_path):
    with pytest.raises(UnsupportedModelError, match=r"variable 'x': start or binding value .* depends on variables"):
        compile_source(tmp_path, "model M Real x(start = v); Real v(start = 1, fixed = true); "
                                 "equation der(x) = v; der(v) = -x; end M;")


# A base class, and a class with a parameter cycle of its own, for the models below that bind a
# parameter to itself or use an array of components (lines 1 to 13 of Broken.mo; the model under
# test starts on line 14).
CYCLE_PACKAGE = """package P
  model Base "Moves at rate k"
    parameter Real k = 1 "Rate, in m/s";
    Real x(start = 0, fixed = true) "Position, in m";
  equation
    der(x) = k;
  end Base;
  model Pair "a = b, b = 2*a"
    parameter Real a = b;
    parameter Real b = 2*a;
  equation
  end Pair;
  // the model under test:
{model}
end P;
"""


@pytest.mark.parametrize("model, message", [
    ("  model M\n    parameter Real k;\n    extends Base(k = k);\n  end M;",  # k of M is the k of Base
     r"Broken\.mo:16: P\.M: the binding of parameter k depends on itself: k -> k$"),
    ("  model M\n    extends Base(k = k);\n  end M;",
     r"Broken\.mo:15: P\.M: the binding of parameter k depends on itself: k -> k$"),
    ("  model M\n    Base sub(k = sub.k);\n  end M;",
     r"Broken\.mo:15: P\.M: the binding of parameter sub\.k depends on itself: sub\.k -> sub\.k$"),
    ("  model M\n    parameter Real a = 1;\n    parameter Real b = 2 + c;\n    parameter Real c = 3*b;\n"
     "    Base sub(k = a + b);\n  end M;",  # a and sub.k depend on the cycle but are not in it
     r"Broken\.mo:16: P\.M: the bindings of parameters b, c depend on each other in a cycle: b -> c -> b$"),
    ("  model M\n    constant Real a = b + 1;\n    constant Real b = a - 1;\n    Base sub(k = a);\n  end M;",
     r"Broken\.mo:15: P\.M: the bindings of constants a, b depend on each other in a cycle: a -> b -> a$"),
    ("  model M\n    parameter Real c = 2*a;\n    parameter Real a = b;\n    parameter Real b = c + 1;\n"
     "    Base sub(k = a);\n  end M;",  # three: from the one declared first, each on the next
     r"Broken\.mo:15: P\.M: the bindings of parameters c, a, b depend on each other in a cycle: c -> a -> b -> c$"),
    ("  model M\n    Pair pair;\n    Base sub(k = pair.a);\n  end M;",  # written in Pair, line 9
     r"Broken\.mo:9: P\.M: the bindings of parameters pair\.a, pair\.b depend on each other in a cycle: "
     r"pair\.a -> pair\.b -> pair\.a$"),
])
def test_a_parameter_binding_that_depends_on_itself_is_refused(tmp_path, model, message):
    """pymoca takes k = k and a = b, b = 2*a as bindings; Modelica forbids a parameter or
    constant whose binding depends on itself. The error names the file, the line of the binding
    and the variables of the cycle."""
    folder = write_model(tmp_path / "src", CYCLE_PACKAGE.format(model=model))
    report = build_models(folder, tmp_path / "out", ["P.M"])
    assert not report.built
    with pytest.raises(UnsupportedModelError, match=message):
        raise report.failures[0].error


def test_an_array_of_components_is_a_clear_error(tmp_path):
    """pymoca flattens Base sub[2] into arrays that its CasADi translation indexes out of bounds
    (a bare CasADi assertion): refused, naming the declaration."""
    model = "  model M\n    parameter Real g = 3;\n    Base sub[2](each k = g);\n  end M;"
    folder = write_model(tmp_path / "src", CYCLE_PACKAGE.format(model=model))
    with pytest.raises(UnsupportedModelError, match=r"Broken\.mo:16: P\.M: sub is an array of components, which "
                                                    r"is not supported; declare the components one by one$"):
        raise build_models(folder, tmp_path / "out", ["P.M"]).failures[0].error


def test_a_parameter_bound_to_the_enclosing_parameter_of_the_same_name_is_no_cycle(tmp_path):
    """sub(k = k) binds sub.k to the enclosing k (MLS 7.2.4): a binding, not a cycle (the built
    FMU's motion is checked in tests/test_modifier_scope.py)."""
    model = "  model M\n    parameter Real k = 3;\n    Base sub(k = k);\n  end M;"
    package = load_package(write_model(tmp_path, CYCLE_PACKAGE.format(model=model)))
    package.check_types("P.M")
    assert package._flat_class("P.M").symbols["sub.k"].value.name == "k"


@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_initialisation_without_solution_fails_naming_the_equation(compiler_fmus, version):
    log = []
    with pytest.raises(FMICallException, match="ExitInitializationMode failed"):
        simulate_fmu(str(compiler_fmus[("InitialNoSolution", version)]), fmi_type="CoSimulation", stop_time=1.0,
                     logger=lambda *arguments: log.append(arguments[-1].decode()))
    assert any("Newton did not converge" in line and "(1+sq(x)) = 0" in line for line in log), log


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_arrays_for_loops_each_sum_size(compiler_fmus, version, kind):
    """der(x[i]) = -k[i] x[i] (for loop, each start) and der(q[i,j]) = -(i+j) q[i,j] (nested
    loops over a 2-D array started at the matrix c): exponentials; total = sum(x)."""
    path = compiler_fmus[("Arrays", version)]
    rates = np.array([1.0, 5.0, 3.0, 4.0])
    result = simulate(path, kind, 2.0, {"k[2]": rates[1]}, output=["total", "corner", "x[2]", "q[1,2]"])
    t = result["time"]
    np.testing.assert_allclose(result["x[2]"], np.exp(-5 * t), atol=TRAJECTORY_TOLERANCE)
    np.testing.assert_allclose(result["total"], np.exp(-np.outer(t, rates)).sum(axis=1), atol=TRAJECTORY_TOLERANCE)
    np.testing.assert_allclose(result["q[1,2]"], 2 * np.exp(-3 * t), atol=TRAJECTORY_TOLERANCE)
    np.testing.assert_allclose(result["corner"], 6 * np.exp(-5 * t), atol=TRAJECTORY_TOLERANCE)
    assert {"x[4]", "q[2,3]", "der(q[2,3])", "k[4]", "c[2,3]"} <= set(variables(path))


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_vector_and_matrix_equations(compiler_fmus, version, kind):
    """der(x) = A x + B u as one equation; y = identity(2) x + fill(0.5, 2); s = ones(2) x."""
    A, B, u = np.array([[0.0, 1.0], [-4.0, -0.4]]), np.array([0.0, 1.0]), 0.25
    result = simulate(compiler_fmus[("MatrixEquations", version)], kind, 3.0, {"u": u, "A[2,1]": -4.0})
    expected = reference(lambda t, x: A @ x + B * u, [1.0, 0.0], result["time"])
    np.testing.assert_allclose(result["y[1]"], expected[0] + 0.5, atol=TRAJECTORY_TOLERANCE)
    np.testing.assert_allclose(result["y[2]"], expected[1] + 0.5, atol=TRAJECTORY_TOLERANCE)
    np.testing.assert_allclose(result["s"], expected.sum(axis=0), atol=TRAJECTORY_TOLERANCE)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_functions_with_algorithm_sections(compiler_fmus, version, kind):
    """horner (local variable, for loop) in der(x); polar (two outputs) in (r, phi) = polar(x, 1)."""
    result = simulate(compiler_fmus[("Functions", version)], kind, 3.0)
    expected = reference(lambda t, x: [-(x[0] ** 2 - 0.5 * x[0] + 0.2)], [0.5], result["time"])[0]
    np.testing.assert_allclose(result["r"], np.hypot(expected, 1.0), atol=TRAJECTORY_TOLERANCE)
    np.testing.assert_allclose(result["phi"], np.arctan2(1.0, expected), atol=TRAJECTORY_TOLERANCE)


def kepler(x: float, eccentricity: float) -> float:
    """z with z - e sin(z) = x, by scipy's brentq (bracketed: the left side is increasing)."""
    return brentq(lambda z: z - eccentricity * np.sin(z) - x, x - 1.0, x + 1.0, xtol=1e-15)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_nonlinear_algebraic_loop_solved_by_newton(compiler_fmus, version, kind):
    """Kepler's equation z - e sin(z) = x inside der(x) = -z/2: against solve_ivp on brentq."""
    eccentricity = 0.7
    result = simulate(compiler_fmus[("NonlinearLoop", version)], kind, 3.0, {"e": eccentricity})
    expected = reference(lambda t, x: [-0.5 * kepler(x[0], eccentricity)], [1.0], result["time"])[0]
    z = np.array([kepler(x, eccentricity) for x in expected])
    np.testing.assert_allclose(result["y"], z**2, atol=TRAJECTORY_TOLERANCE)


@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_directional_derivatives_are_exact_through_the_loop(compiler_fmus, version):
    """dz/dx = 1/(1 - e cos z) by the implicit function theorem: A = -z'(x)/2, C = 2 z z'(x)."""
    linearisation = linearise(compiler_fmus[("NonlinearLoop", version)], state={"x": 0.8}, method="directional")
    z = kepler(0.8, 0.5)
    slope = 1 / (1 - 0.5 * np.cos(z))
    # the Jacobian is evaluated in closed form at Newton's z, itself within 1e-12 of brentq's
    np.testing.assert_allclose(linearisation.A, [[-0.5 * slope]], rtol=1e-10)
    np.testing.assert_allclose(linearisation.C, [[2 * z * slope]], rtol=1e-10)


def test_algebraic_loop_dependencies_in_the_model_description(compiler_fmus):
    outputs = read_model_description(str(compiler_fmus[("NonlinearLoop", 2)])).outputs
    [y] = outputs
    assert [d.name for d in y.dependencies] == ["x"]


@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_unsolvable_loop_rejects_the_step_naming_the_equation(compiler_fmus, version):
    """z^2 + 1 = x has no real solution once x = 2 - t < 1: the step past t = 1 is rejected."""
    time, outcome, log = co_simulate_until_rejected(compiler_fmus[("LoopWithoutSolution", version)], version, 2.0, 0.25)
    assert outcome == "discard"
    assert time == pytest.approx(1.0)
    assert any("nonlinear algebraic loop not solved" in line and "(1+sq(z))-x) = 0" in line for line in log), log


def test_algebraic_loop_is_torn_to_its_nonlinear_core(tmp_path):
    """In {a = 2 z + x, z + 0.3 sin(a) = x} the first equation is affine in both unknowns: one is
    made explicit from it, and Newton iterates on the other alone."""
    model = compile_source(tmp_path, "model M Real x(start = 1, fixed = true); Real z; Real a; "
                                     "equation a = 2*z + x; z + 0.3*sin(a) = x; der(x) = -z; end M;")
    [loop] = model.loops
    assert loop.unknowns.numel() == 1 and loop.residual.numel() == 1
    assert str(loop.unknowns) in ("z", "a")


def test_a_model_without_algebraic_loops_has_no_newton(compiler_fmus):
    """Linear blocks stay symbolic solves: no rootfinder in the generated code of the pendulum."""
    import zipfile

    with zipfile.ZipFile(compiler_fmus[("Division", 2)]) as archive:
        assert "newton" not in archive.read("sources/model_casadi.c").decode()
