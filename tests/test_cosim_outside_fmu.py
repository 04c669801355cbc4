"""An FMU from outside the suite swaps in: a C controller with other variable names, via a map.

The controller is written here in C against the FMI 2.0 headers fmpy ships, compiled with gcc
and zipped by hand, so nothing of pythonfmu or of the suite's controller base is involved.
"""
from __future__ import annotations

import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest

from cosim.config import Component, Scenario, SystemConfig
from cosim.master import simulate
from cosim.name_map import load_name_map
from validation import truth

FMPY_HEADERS = Path(fmpy.__file__).parent / "c-code"
MODEL_IDENTIFIER = "OutsideController"
INPUT_NAMES = ("pos", "ang1", "ang2", "vel", "rate1", "rate2", "pos_ref")
GAIN_NAMES = ("k_pos", "k_ang1", "k_ang2", "k_vel", "k_rate1", "k_rate2")
SUITE_STATE_NAMES = truth.STATE_NAMES  # the suite's state order, SI units

C_SOURCE = r"""
/* Static state feedback force = -sum k_i (s_i - ref_i), FMI 2.0 Co-Simulation.
   Value references: 0-6 inputs (pos, ang1, ang2, vel, rate1, rate2, pos_ref), 7 output force,
   8-13 parameters k_pos ... k_rate2. The force is computed at the start of each step; a step
   with a non-finite measurement or an angle beyond 1 rad (outside the range a linear design is
   valid for) fails with fmi2Error instead of commanding a meaningless force. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

#define N_VALUES 14
#define FORCE 7
typedef struct { double values[N_VALUES]; } Instance;

static void compute_force(Instance *m) {
    double force = 0.0;
    for (int i = 0; i < 6; i++) {
        double reference = (i == 0) ? m->values[6] : 0.0;
        force -= m->values[8 + i] * (m->values[i] - reference);
    }
    m->values[FORCE] = force;
}

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging) {
    if (type != fmi2CoSimulation) return NULL;
    return calloc(1, sizeof(Instance));
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDefined, fmi2Real stop) { return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { compute_force((Instance *)c); return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { memset(c, 0, sizeof(Instance)); return fmi2OK; }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] >= N_VALUES) return fmi2Error; value[i] = ((Instance *)c)->values[vr[i]]; }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] >= N_VALUES || vr[i] == FORCE) return fmi2Error; ((Instance *)c)->values[vr[i]] = value[i]; }
    return fmi2OK;
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    const double *v = ((Instance *)c)->values;
    for (int i = 0; i < 7; i++) if (!isfinite(v[i])) return fmi2Error;
    if (fabs(v[1]) > 1.0 || fabs(v[2]) > 1.0) return fmi2Error;
    compute_force((Instance *)c);
    return fmi2OK;
}
/* Unused parts of the API: present because importers bind every function. */
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size) { return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[],
                                        size_t nz, const fmi2Real dz[], fmi2Real du[]) { return fmi2Error; }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) { return fmi2Error; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) { return fmi2Error; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) { return fmi2Error; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) { return fmi2Error; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) { return fmi2Error; }
"""


def _model_description() -> str:
    variables = [f'<ScalarVariable name="{n}" valueReference="{i}" causality="input"><Real start="0"/></ScalarVariable>'
                 for i, n in enumerate(INPUT_NAMES)]
    variables.append('<ScalarVariable name="force" valueReference="7" causality="output"><Real/></ScalarVariable>')
    variables += [f'<ScalarVariable name="{n}" valueReference="{8 + i}" causality="parameter" variability="fixed">'
                  f'<Real start="0"/></ScalarVariable>' for i, n in enumerate(GAIN_NAMES)]
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{MODEL_IDENTIFIER}" guid="{{8c4e810f-3df3-4a00-8276-176fa3c9f000}}"
    generationTool="gcc by hand" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    {chr(10).join(variables)}
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="8"/></Outputs></ModelStructure>
</fmiModelDescription>
"""


@pytest.fixture(scope="session")
def outside_controller_fmu(tmp_path_factory) -> Path:
    """The C controller FMU, compiled once per session."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc is needed to compile the outside controller FMU")
    folder = tmp_path_factory.mktemp("outside_fmu")
    source = folder / f"{MODEL_IDENTIFIER}.c"
    source.write_text(C_SOURCE)
    library = folder / f"{MODEL_IDENTIFIER}.so"
    subprocess.run(["gcc", "-shared", "-fPIC", "-O2", "-Wall", "-Werror", "-Wno-unused-parameter",
                    f"-I{FMPY_HEADERS}", "-o", str(library), str(source)], check=True)
    fmu_path = folder / f"{MODEL_IDENTIFIER}.fmu"
    with zipfile.ZipFile(fmu_path, "w") as archive:
        archive.writestr("modelDescription.xml", _model_description())
        archive.write(library, f"binaries/linux64/{MODEL_IDENTIFIER}.so")
        archive.write(source, f"sources/{MODEL_IDENTIFIER}.c")
    return fmu_path


@pytest.fixture(scope="session")
def lqr_gain(upright) -> np.ndarray:
    """The LQR gain for the suite controller's documented default weights, solved here with scipy."""
    from design import lqr_gain

    return lqr_gain(*upright).ravel()


def _write_map(path: Path, gain: np.ndarray) -> Path:
    names = "\n".join(f'{suite} = "{own}"' for own, suite in zip(INPUT_NAMES, (*SUITE_STATE_NAMES, "x_ref")))
    gains = "\n".join(f"{name} = {float(value)!r}" for name, value in zip(GAIN_NAMES, gain))
    path.write_text(f'[variables]\n{names}\nF = "force"\n\n[start_values]\n{gains}\n')
    return path


def test_outside_c_controller_swaps_in_through_a_name_map(plant_fmus, controllers, outside_controller_fmu,
                                                          lqr_gain, tmp_path):
    # Same gain, same inputs, same zero-order hold: the trajectories agree to rounding. 1e-9
    # (SI units) allows for the two controllers summing the six products in different orders.
    name_map = load_name_map(_write_map(tmp_path / "map.toml", lqr_gain))
    plant = Component("plant", plant_fmus[("inverted", 2)], start_values={"theta1": 0.1})
    outside = Component("controller", outside_controller_fmu, start_values=name_map.start_values,
                        aliases=name_map.aliases)
    scenario = Scenario(stop_time=10.0, step_size=1e-3)
    swapped = simulate(SystemConfig((outside, plant)), scenario)
    suite = simulate(SystemConfig((Component("controller", controllers["LqrController"]), plant)), scenario)
    assert (swapped[[f"plant.{s}" for s in SUITE_STATE_NAMES]].iloc[-1].abs() < 1e-3).all()
    states = [f"plant.{s}" for s in SUITE_STATE_NAMES]
    np.testing.assert_allclose(swapped[states].to_numpy(), suite[states].to_numpy(), rtol=0, atol=1e-9)
    np.testing.assert_allclose(swapped["controller.force"], suite["controller.F"], rtol=0, atol=1e-9)


def test_outside_controller_with_dipc_simulate(plant_fmus, outside_controller_fmu, lqr_gain, tmp_path):
    from reports.cli import main as dipc

    out = tmp_path / "outside.parquet"
    status = dipc(["simulate", "--plant", str(plant_fmus[("inverted", 3)]), "--controller", str(outside_controller_fmu),
                   "--map", f"controller={_write_map(tmp_path / 'map.toml', lqr_gain)}", "--set", "plant.theta1=0.1",
                   "--stop", "10", "--out", str(out)])
    assert status == 0
    import pandas as pd
    final = pd.read_parquet(out)[[f"plant.{s}" for s in SUITE_STATE_NAMES]].iloc[-1]
    assert (final.abs() < 1e-3).all()


def test_misspelt_connection_to_the_outside_controller_names_fmu_and_variable(plant_fmus, outside_controller_fmu):
    from cosim.config import Connection
    from cosim.errors import UnknownVariableError

    components = (Component("controller", outside_controller_fmu), Component("plant", plant_fmus[("inverted", 2)]))
    with pytest.raises(UnknownVariableError, match=r"OutsideController\.fmu.*'position'"):
        simulate(SystemConfig(components, (Connection("plant.x", "controller.position"),)), Scenario(stop_time=0.1))


def test_a_failing_step_names_the_fmu_function_and_time(plant_fmus, outside_controller_fmu):
    from cosim.errors import FmuCallError

    aliases = dict(zip(INPUT_NAMES, (*SUITE_STATE_NAMES, "x_ref")), force="F")
    components = (Component("controller", outside_controller_fmu, aliases=aliases),
                  Component("plant", plant_fmus[("inverted", 2)], start_values={"theta1": 1.5}))
    with pytest.raises(FmuCallError, match=r"OutsideController\.fmu: fmi2DoStep returned status 3 at t = 0 s"):
        simulate(SystemConfig(components), Scenario(stop_time=0.1, step_size=1e-2))


@pytest.mark.parametrize("entry, message", [("ctrl={map}", r"--map names unknown components \['ctrl'\]"),
                                            ("{map}", "--map .*expected COMPONENT=FILE, e.g. controller=names.toml")],
                         ids=["unknown-component", "no-component"])
def test_dipc_simulate_refuses_a_map_for_no_component(plant_fmus, outside_controller_fmu, lqr_gain, tmp_path,
                                                       capsys, entry, message):
    from reports.cli import main as dipc

    map_file = _write_map(tmp_path / "map.toml", lqr_gain)
    status = dipc(["simulate", "--plant", str(plant_fmus[("inverted", 2)]), "--controller", str(outside_controller_fmu),
                   "--map", entry.format(map=map_file), "--stop", "0.01", "--out", str(tmp_path / "r.csv")])
    assert status == 2  # unusable input
    assert re.search(message, capsys.readouterr().err)
    assert not (tmp_path / "r.csv").exists()


def test_dipc_simulate_with_explicit_connections(plant_fmus, outside_controller_fmu, lqr_gain, tmp_path):
    """Connections given on the command line replace matching by name: the outside controller's
    own names, with only its gains from a name map, reach the same upright state."""
    import pandas as pd

    from reports.cli import main as dipc

    gains = "\n".join(f"{name} = {float(value)!r}" for name, value in zip(GAIN_NAMES, lqr_gain))
    (tmp_path / "gains.toml").write_text(f"[start_values]\n{gains}\n")
    own = dict(zip(SUITE_STATE_NAMES, INPUT_NAMES))
    connect = [f"plant.{suite}=controller.{name}" for suite, name in own.items()] + ["controller.force=plant.F"]
    out = tmp_path / "connected.csv"
    status = dipc(["simulate", "--plant", str(plant_fmus[("inverted", 2)]), "--controller", str(outside_controller_fmu),
                   "--map", f"controller={tmp_path / 'gains.toml'}", *[a for c in connect for a in ("--connect", c)],
                   "--set", "plant.theta1=0.1", "--stop", "10", "--out", str(out)])
    assert status == 0
    final = pd.read_csv(out)[[f"plant.{s}" for s in SUITE_STATE_NAMES]].iloc[-1]
    assert (final.abs() < 1e-3).all()
