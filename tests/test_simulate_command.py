"""``dipc simulate`` as a user meets it: what it records, the summary and the plot, and what it
refuses or warns about before running (outputs or calculated parameters given start values, a
controller connected to nothing, a controller designed for another plant)."""
from __future__ import annotations

import contextlib
import io
import zipfile
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from fmpy import read_model_description

from cosim.system_checks import settable_problem
from faulty_fmu import BEHAVIOURS
from reports.cli import main as dipc
from test_cosim_outside_fmu import outside_controller_fmu  # noqa: F401 (a fixture)

STATES = ("x", "theta1", "theta2", "v", "omega1", "omega2")


def _simulate(plant, controller, tmp_path, *options: str) -> list[str]:
    return ["simulate", "--plant", str(plant), "--controller", str(controller), "--out", str(tmp_path / "run.csv"),
            *options]


@pytest.fixture(scope="module")
def lqr_run(plant_fmus, controllers, tmp_path_factory):
    """One upright LQR run from theta1 = 0.1 rad over 10 s: (status, printed lines, result, folder)."""
    folder = tmp_path_factory.mktemp("lqr")
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        status = dipc(_simulate(plant_fmus["inverted", 2], controllers["LqrController"], folder,
                                "--set", "plant.theta1=0.1", "--plot", str(folder / "run.svg")))
    return status, buffer.getvalue().splitlines(), pd.read_csv(folder / "run.csv"), folder


def test_every_plant_output_is_recorded_by_default(lqr_run, plant_fmus):
    status, _, result, _ = lqr_run
    assert status == 0
    description = read_model_description(str(plant_fmus["inverted", 2]))
    outputs = {f"plant.{v.name}" for v in description.modelVariables if v.causality == "output"}
    assert len(outputs) >= 15 and outputs <= set(result.columns)


def test_the_summary_states_final_values_peak_force_settling_and_the_result(lqr_run):
    status, lines, result, folder = lqr_run
    final = next(line for line in lines if line.startswith("final state: "))
    for state in STATES:  # printed to 4 significant digits: compare at that precision
        printed = float(final.split(f"plant.{state} = ")[1].split()[0].rstrip(","))
        assert printed == pytest.approx(result[f"plant.{state}"].iloc[-1], rel=5e-4, abs=1e-12)
    peak = next(line for line in lines if line.startswith("peak |plant.F"))
    assert float(peak.split("| = ")[1].split()[0]) == pytest.approx(result["controller.F"].abs().max(), rel=5e-4)
    assert " N at t = " in peak
    # LQR on the upright linearisation stabilises the equilibrium: after 10 s every state rests
    assert any(line.startswith("settled: yes") for line in lines)
    assert any(line.startswith("simulated t = 0 .. 10 s (10000 steps) in ") and "wall time" in line for line in lines)
    assert f"result: {folder / 'run.csv'} (10001 rows" in "\n".join(lines)


def test_the_plot_shows_the_states_and_the_force_with_units(lqr_run):
    _, lines, _, folder = lqr_run
    svg = (folder / "run.svg").read_text()
    for label in ("plant.x [m]", "plant.theta1 [rad]", "plant.omega2 [rad/s]", "time [s]"):
        assert label in svg
    assert "plant.F (= controller.F) [N]" in svg
    assert f"plot: {folder / 'run.svg'}" in lines


@pytest.mark.parametrize("suffix, magic", [(".png", b"\x89PNG"), (".pdf", b"%PDF")])
def test_the_plot_formats(plant_fmus, controllers, tmp_path, suffix, magic):
    plot = tmp_path / f"run{suffix}"
    assert dipc(_simulate(plant_fmus["inverted", 2], controllers["LqrController"], tmp_path, "--stop", "0.2",
                          "--plot", str(plot))) == 0
    assert plot.read_bytes().startswith(magic)


def test_an_unknown_plot_format_is_refused_before_running(plant_fmus, controllers, tmp_path, capsys):
    assert dipc(_simulate(plant_fmus["inverted", 2], controllers["LqrController"], tmp_path,
                          "--plot", str(tmp_path / "run.gif"))) == 2
    assert "--plot" in capsys.readouterr().err and not (tmp_path / "run.csv").exists()


def test_a_diverging_loop_says_it_did_not_settle_and_warns_of_the_design(plant_fmus, controllers, tmp_path, capsys):
    gantry = plant_fmus["gantry", 2]
    assert dipc(_simulate(gantry, controllers["LqrController"], tmp_path, "--set", "plant.theta1=0.1")) == 0
    printed = capsys.readouterr()
    assert ("warning: controller's gain was designed for the plant model InvertedDoublePendulum, but it controls "
            "DIPC.GantryDoublePendulum") in printed.err
    assert "settled: no, still moving: plant.x" in printed.out


def test_a_controller_designed_for_other_plant_parameters_is_warned_about(plant_fmus, controllers, tmp_path, capsys):
    assert dipc(_simulate(plant_fmus["inverted", 2], controllers["LqrController"], tmp_path, "--stop", "0.1",
                          "--set", "plant.m1=2.5")) == 0
    assert "controller's gain was designed for other plant parameters: m1 = 2.5 (designed at 1)" \
        in capsys.readouterr().err


def test_the_matching_plant_gives_no_warning(plant_fmus, controllers, tmp_path, capsys):
    assert dipc(_simulate(plant_fmus["inverted", 2], controllers["LqrController"], tmp_path, "--stop", "0.1")) == 0
    assert "warning" not in capsys.readouterr().err


def test_a_controller_whose_names_match_nothing_is_refused_with_the_closest_names(plant_fmus, outside_controller_fmu,
                                                                                tmp_path, capsys):
    assert dipc(_simulate(plant_fmus["inverted", 2], outside_controller_fmu, tmp_path)) == 2
    error = capsys.readouterr().err
    assert "no input of controller (OutsideController.fmu) is connected: pos (" in error
    assert all(name in error for name in ("ang1", "ang2", "vel", "rate1", "rate2", "pos_ref"))
    assert "no input of plant (InvertedDoublePendulum.fmu) is connected: F (closest outputs: controller.force)" in error
    assert "--map" in error and not (tmp_path / "run.csv").exists()


@pytest.mark.parametrize("setting, message", [
    ("plant.xm1=1", "plant.xm1 is an output the FMU computes, output (continuous, initial calculated)"),
    ("controller.K_x=1", "controller.K_x is a calculated (final) parameter, calculatedParameter (fixed"),
    ("plant.up=-1", "plant.up is a calculated (final) parameter"),  # final in the Modelica source
    ("plant.m1=-1", "plant.m1 = -1 is outside its range [0, inf] kg (parameter)"),  # min = 0 in the source
])
def test_a_start_value_the_fmu_cannot_take_is_refused_with_its_kind(plant_fmus, controllers, tmp_path, capsys,
                                                                     setting, message):
    assert dipc(_simulate(plant_fmus["inverted", 2], controllers["LqrController"], tmp_path, "--set", setting)) == 2
    error = capsys.readouterr().err
    assert message in error and "fmi2SetReal" not in error


def test_a_state_parameter_or_input_takes_a_start_value(plant_fmus, controllers, tmp_path):
    assert dipc(_simulate(plant_fmus["inverted", 2], controllers["LqrController"], tmp_path, "--stop", "0.01",
                          "--set", "plant.theta1=0.2", "--set", "plant.m2=1.5", "--set", "controller.x_ref=0.5")) == 0
    first = pd.read_csv(tmp_path / "run.csv").iloc[0]
    assert first["plant.theta1"] == 0.2


def _variable(**attributes):
    defaults = dict(causality="parameter", variability="fixed", initial="exact", min=None, max=None, unit="kg",
                    declaredType=None)
    return SimpleNamespace(**{**defaults, **attributes})


def test_the_declared_range_and_the_variability_decide_what_may_be_set():
    assert settable_problem(_variable(min="0", max="10"), 10.0) is None
    assert settable_problem(_variable(min="0", max="10"), -0.5) == "= -0.5 is outside its range [0, 10] kg (parameter)"
    assert settable_problem(_variable(min="0"), 11.0) is None
    assert "outside its range [-inf, 3]" in settable_problem(_variable(max="3"), 4.0)
    unit_type = SimpleNamespace(min="1", max=None, unit="m")  # the declared type's range counts
    assert "outside its range [1, inf] m" in settable_problem(_variable(unit=None, declaredType=unit_type), 0.5)
    assert settable_problem(_variable(variability="constant"), 1.0).startswith("is a constant")
    assert settable_problem(_variable(causality="local", variability="continuous", initial="calculated"),
                            1.0).startswith("is a local variable the FMU computes")
    assert settable_problem(_variable(causality="output", variability="continuous", initial="exact"), 1.0) is None


@pytest.mark.parametrize("behaviour, message", [
    ("error", "fmi2DoStep returned status 3 at t = 0.05 s"),
    ("nan", "diverged at t = 0.06 s"),
])
def test_a_run_failing_part_way_writes_the_trajectory_up_to_the_failure(faulty_fmu, controllers, tmp_path, capsys,
                                                                        behaviour, message):
    out = tmp_path / "run.csv"
    status = dipc(["simulate", "--plant", str(faulty_fmu), "--controller", str(controllers["OpenLoopController"]),
                   "--allow-unconnected", "--set", f"plant.behaviour={BEHAVIOURS[behaviour]}",
                   "--set", "plant.fault_time=0.05",
                   "--stop", "0.1", "--step", "0.01", "--out", str(out), "--plot", str(tmp_path / "run.svg")])
    assert status == 1
    error = capsys.readouterr().err
    assert f"the plot up to the failure is {tmp_path / 'run.svg'}" in error
    assert "plant.x" in (tmp_path / "run.svg").read_text()
    assert message in error
    result = pd.read_csv(out)
    # The probe integrates dx/dt = -k x (k = 1) by explicit Euler with h = 0.01, so x_k = 0.99^k
    # (to rounding, a few ulp per step: rtol 1e-12) up to the failing step; every row written is finite.
    assert np.isfinite(result["plant.x"]).all()
    np.testing.assert_allclose(result["plant.x"], 0.99 ** np.arange(len(result)), rtol=1e-12)
    last = result["time"].iloc[-1]
    assert f"the trajectory up to the failure (t = 0 .. {last:g} s, {len(result)} rows) is written to {out}" in error
    assert last == pytest.approx(0.05)


def test_a_native_controller_whose_design_refuses_its_tuning_is_unusable_input(plant_fmus, native_controllers,
                                                                               tmp_path, capsys):
    """q_x = -1 makes the LQR cost unbounded: refused before running (exit 2), not an internal error."""
    status = dipc(_simulate(plant_fmus["inverted", 2], native_controllers["LqrController", 2], tmp_path,
                            "--set", "controller.q_x=-1", "--stop", "0.1"))
    assert status == 2
    assert ("the native controller's gain cannot be designed: LQR weights: expected q_<state> >= 0 and r_F > 0, "
            "got q_x = -1") in capsys.readouterr().err
    assert not (tmp_path / "run.csv").exists()


@pytest.mark.parametrize("content, problem", [
    (b"not a zip", "not a zip archive"),
    (None, "no modelDescription.xml at the root of the archive"),  # a zip of something else
])
def test_a_plant_file_that_is_no_fmu_is_refused_before_a_native_gain_is_designed(native_controllers, tmp_path,
                                                                                 capsys, content, problem):
    plant = tmp_path / "notanfmu.fmu"
    if content is None:
        with zipfile.ZipFile(plant, "w") as archive:
            archive.writestr("notes.txt", "no model here")
    else:
        plant.write_bytes(content)
    assert dipc(_simulate(plant, native_controllers["LqrController", 2], tmp_path)) == 2
    error = capsys.readouterr().err
    assert f"dipc simulate: {plant}: {problem}" in error and "internal error" not in error


def test_a_parameter_outside_its_range_is_refused_before_a_native_gain_is_designed(plant_fmus, native_controllers,
                                                                                   tmp_path, capsys):
    """The design linearises the plant at its parameters: the range check must come first."""
    assert dipc(_simulate(plant_fmus["inverted", 2], native_controllers["LqrController", 2], tmp_path,
                          "--set", "plant.m3=-1")) == 2
    error = capsys.readouterr().err
    assert "plant.m3 = -1 is outside its range [0, inf] kg" in error
    assert "fmi2SetReal" not in error and "internal error" not in error


@pytest.mark.parametrize("controller_kind", ["python", "native"])
def test_a_plant_failing_at_its_parameters_is_a_failed_run_with_the_fmus_own_words(
        plant_fmus, controllers, native_controllers, tmp_path, capsys, controller_kind):
    """l2 = 0 divides by zero in the plant's equations: a model failure (exit 1), told by the
    FMU's own log line, whether it shows in the run or in the native controller's design."""
    controller = (controllers["LqrController"] if controller_kind == "python"
                  else native_controllers["LqrController", 2])
    assert dipc(_simulate(plant_fmus["inverted", 2], controller, tmp_path, "--set", "plant.l2=0")) == 1
    error = capsys.readouterr().err
    assert "InvertedDoublePendulum.fmu: fmi2" in error
    assert "the FMU logged:\n    " in error and "model evaluation gave NaN or infinity at time 0" in error
    assert "please report it" not in error


def test_a_controller_whose_force_drives_nothing_is_refused_or_run_with_a_warning(faulty_fmu, controllers, tmp_path,
                                                                                 capsys):
    """The probe plant has no input: the LQR's F would go nowhere while its measurement x is fed,
    and the run would 'settle'."""
    run = _simulate(faulty_fmu, controllers["LqrController"], tmp_path, "--stop", "0.1")
    assert dipc(run) == 2
    error = capsys.readouterr().err
    assert "no output of controller (LqrController.fmu) drives anything: controller.F; inputs nothing drives: " \
           "controller.theta1, controller.theta2" in error
    assert not (tmp_path / "run.csv").exists()
    assert dipc([*run, "--allow-unconnected"]) == 0
    printed = capsys.readouterr()
    assert "warning: no output of controller (LqrController.fmu) drives anything: controller.F" in printed.err
    assert (tmp_path / "run.csv").exists()


def test_overriding_one_designed_gain_keeps_the_design_for_the_others(plant_fmus, native_controllers, tmp_path):
    """--set controller.K_x=5 replaces K_x only: the first force is -K s with the other five
    gains of the LQR design (an independent Riccati solution), not 0."""
    from design import force_model, lqr_gain  # the tests' own design, independent of the suite's

    plant = plant_fmus["inverted", 2]
    assert dipc(_simulate(plant, native_controllers["LqrController", 2], tmp_path, "--stop", "0.01",
                          "--set", "controller.K_x=5", "--set", "plant.theta1=0.05", "--set", "plant.x=0.2")) == 0
    gain = lqr_gain(*force_model(plant)).ravel()
    gain[0] = 5.0
    first = pd.read_csv(tmp_path / "run.csv", dtype=float).iloc[0]
    state = np.array([first[f"plant.{name}"] for name in STATES])
    assert first["controller.F"] == pytest.approx(-gain @ state, rel=1e-10)


def test_expect_settled_fails_a_fallen_pendulum_and_passes_a_settled_one(plant_fmus, controllers, tmp_path, capsys):
    # the LQR designed for the upright plant lets the gantry's pendulum swing on (see above)
    assert dipc(_simulate(plant_fmus["gantry", 2], controllers["LqrController"], tmp_path, "--set", "plant.theta1=0.1",
                          "--expect-settled")) == 1
    printed = capsys.readouterr()
    assert "settled: no" in printed.out
    assert "--expect-settled: the run did not settle (plant.x" in printed.err
    assert dipc(_simulate(plant_fmus["inverted", 2], controllers["LqrController"], tmp_path, "--set", "plant.theta1=0.1",
                          "--expect-settled")) == 0
    assert "settled: yes" in capsys.readouterr().out


def test_an_impulse_is_told_apart_from_the_controllers_force(plant_fmus, native_controllers, tmp_path, capsys):
    """0.5 N·s in one 1 ms step adds 500 N to plant.F: the summary gives the controller's own
    peak (from its recorded output) before the applied one, and the plot draws the command."""
    assert dipc(_simulate(plant_fmus["inverted", 2], native_controllers["LqrController", 2], tmp_path, "--stop", "2",
                          "--disturbance", "plant.F:impulse:1.0:0.5", "--plot", str(tmp_path / "run.svg"))) == 0
    lines = capsys.readouterr().out.splitlines()
    result = pd.read_csv(tmp_path / "run.csv")
    commanded = next(line for line in lines if line.startswith("peak |controller.F| = "))
    applied = next(line for line in lines if line.startswith("peak |plant.F (as applied: controller.F with the "))
    assert float(commanded.split("| = ")[1].split()[0]) == pytest.approx(result["controller.F"].abs().max(), rel=5e-4)
    assert float(applied.split("| = ")[1].split()[0]) == pytest.approx(500.0, rel=0.05)
    assert result["controller.F"].abs().max() < 50  # the command is the controller's, not the impulse
    svg = (tmp_path / "run.svg").read_text()
    assert "controller.F [N]" in svg and "dashed: plant.F changed by a disturbance" in svg


def _text_boxes(figure) -> list:
    """The drawn extents of every label, title and tick label of a figure, with their texts."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(figure)  # drawn as a PNG is
    canvas.draw()
    renderer = canvas.get_renderer()
    def drawn_ticks(axis, limits) -> list:  # matplotlib keeps labels of ticks outside the view, undrawn
        low, high = sorted(limits)
        return [tick.label1 for tick in axis.get_major_ticks() if low <= tick.get_loc() <= high]

    texts = [text for axes in figure.axes for text in (axes.yaxis.label, axes.xaxis.label, axes.title,
                                                       *drawn_ticks(axes.xaxis, axes.get_xlim()),
                                                       *drawn_ticks(axes.yaxis, axes.get_ylim()))
             if text.get_visible() and text.get_text()]
    return [(text.get_text(), text.get_window_extent(renderer)) for text in texts]


@pytest.mark.parametrize("disturbed", [False, True])
def test_no_two_labels_of_the_plot_overlap(plant_fmus, native_controllers, tmp_path, disturbed):
    from cosim.commands import build_scenario, build_system
    from cosim.master import CoSimulation
    from cosim.run_summary import run_figure, run_signals
    from reports.cli import build_parser

    options = ["--disturbance", "plant.F:impulse:0.5:0.5"] if disturbed else []
    args = build_parser().parse_args(_simulate(plant_fmus["inverted", 2], native_controllers["LqrController", 2],
                                               tmp_path, "--stop", "1", *options))
    system, on_grid = build_system(args, tmp_path)
    from cosim.controllers.native import with_designed_gains

    with CoSimulation(with_designed_gains(system), build_scenario(args, on_grid)) as cosimulation:
        result = cosimulation.run_recording()
        signals = run_signals(cosimulation, result)
    boxes = _text_boxes(run_figure(result, signals))
    assert any(text == "controller.F [N]" for text, _ in boxes)  # the input panel's label, short
    overlapping = [(a, b) for k, (a, box_a) in enumerate(boxes) for b, box_b in boxes[k + 1:] if box_a.overlaps(box_b)]
    assert overlapping == []
