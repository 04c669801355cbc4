"""A misbehaving FMI 2.0 Co-Simulation FMU, written in C and built with gcc, for fault tests.

It integrates dx/dt = -k x (x(0) = 1) with explicit Euler steps. Parameter ``behaviour`` picks
the fault, from the first step at or after ``fault_time`` (s):

===  ===================================================================
0    none
1    ``abort()`` in fmi2DoStep: the process dies
2    an endless loop in fmi2DoStep: a hang
3    fmi2DoStep returns fmi2Discard
4    fmi2DoStep returns fmi2Error
5    fmi2DoStep returns fmi2OK but the output x becomes NaN (a silent divergence)
===  ===================================================================

Parameter ``step_delay`` (s) sleeps in every step, so a test can make a run last long enough
to interrupt it.
"""
from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy

MODEL_IDENTIFIER = "FaultyProbe"
GUID = "{0d7c4a57-9f1e-4bb0-8a63-7a3c1de0c0de}"
BEHAVIOURS = {"none": 0, "abort": 1, "hang": 2, "discard": 3, "error": 4, "nan": 5}

_PARAMETERS = ("k", "behaviour", "step_delay", "fault_time")
_MODEL_VARIABLES = "\n".join(
    f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="{causality}" '
    f'variability="{variability}" initial="exact"><Real start="{start}"/></ScalarVariable>'
    for vr, (name, causality, variability, start) in enumerate(
        [("x", "output", "continuous", 1), ("k", "parameter", "fixed", 1), ("behaviour", "parameter", "fixed", 0),
         ("step_delay", "parameter", "fixed", 0), ("fault_time", "parameter", "fixed", 0)]))

MODEL_DESCRIPTION = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{MODEL_IDENTIFIER}" guid="{GUID}" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
{_MODEL_VARIABLES}
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="1"/></Outputs>
    <InitialUnknowns><Unknown index="1"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""

SOURCE = r"""
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "fmi2Functions.h"

enum { X, K, BEHAVIOUR, STEP_DELAY, FAULT_TIME, N };
typedef struct { double values[N]; } Probe;

static void defaults(Probe *p) { memset(p, 0, sizeof *p); p->values[X] = 1.0; p->values[K] = 1.0; }

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) { return fmi2OK; }
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging) {
    Probe *p = calloc(1, sizeof(Probe));
    defaults(p);
    return p;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDefined, fmi2Real stop) { return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { defaults((Probe *)c); return fmi2OK; }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] >= N) return fmi2Error; value[i] = ((Probe *)c)->values[vr[i]]; }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    for (size_t i = 0; i < n; i++) { if (vr[i] >= N) return fmi2Error; ((Probe *)c)->values[vr[i]] = value[i]; }
    return fmi2OK;
}
#define NOT_SUPPORTED(NAME, ...) fmi2Status NAME(__VA_ARGS__) { return fmi2Error; }
NOT_SUPPORTED(fmi2GetInteger, fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[])
NOT_SUPPORTED(fmi2GetBoolean, fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[])
NOT_SUPPORTED(fmi2GetString, fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[])
NOT_SUPPORTED(fmi2SetInteger, fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[])
NOT_SUPPORTED(fmi2SetBoolean, fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[])
NOT_SUPPORTED(fmi2SetString, fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[])
NOT_SUPPORTED(fmi2GetFMUstate, fmi2Component c, fmi2FMUstate *s)
NOT_SUPPORTED(fmi2SetFMUstate, fmi2Component c, fmi2FMUstate s)
NOT_SUPPORTED(fmi2FreeFMUstate, fmi2Component c, fmi2FMUstate *s)
NOT_SUPPORTED(fmi2SerializedFMUstateSize, fmi2Component c, fmi2FMUstate s, size_t *size)
NOT_SUPPORTED(fmi2SerializeFMUstate, fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size)
NOT_SUPPORTED(fmi2DeSerializeFMUstate, fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *s)
NOT_SUPPORTED(fmi2GetDirectionalDerivative, fmi2Component c, const fmi2ValueReference u[], size_t nu,
              const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[])
NOT_SUPPORTED(fmi2SetRealInputDerivatives, fmi2Component c, const fmi2ValueReference vr[], size_t n,
              const fmi2Integer order[], const fmi2Real value[])
NOT_SUPPORTED(fmi2GetRealOutputDerivatives, fmi2Component c, const fmi2ValueReference vr[], size_t n,
              const fmi2Integer order[], fmi2Real value[])
NOT_SUPPORTED(fmi2CancelStep, fmi2Component c)
NOT_SUPPORTED(fmi2GetStatus, fmi2Component c, const fmi2StatusKind s, fmi2Status *v)
NOT_SUPPORTED(fmi2GetRealStatus, fmi2Component c, const fmi2StatusKind s, fmi2Real *v)
NOT_SUPPORTED(fmi2GetIntegerStatus, fmi2Component c, const fmi2StatusKind s, fmi2Integer *v)
NOT_SUPPORTED(fmi2GetBooleanStatus, fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v)
NOT_SUPPORTED(fmi2GetStringStatus, fmi2Component c, const fmi2StatusKind s, fmi2String *v)

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Probe *p = (Probe *)c;
    int behaviour = t + 1e-12 >= p->values[FAULT_TIME] ? (int)p->values[BEHAVIOUR] : 0;
    if (p->values[STEP_DELAY] > 0) {
        double delay = p->values[STEP_DELAY];
        struct timespec pause = { (time_t)delay, (long)((delay - (time_t)delay) * 1e9) };
        nanosleep(&pause, NULL);
    }
    switch (behaviour) {
    case 1: abort();
    case 2: { volatile int spinning = 1; while (spinning) {} }
    case 3: return fmi2Discard;
    case 4: return fmi2Error;
    case 5: p->values[X] = NAN; return fmi2OK;
    default: p->values[X] -= h * p->values[K] * p->values[X]; return fmi2OK;
    }
}
"""


def build_faulty_fmu(folder: Path) -> Path:
    """Compile the faulty FMU into ``folder``; return the ``.fmu`` path."""
    folder.mkdir(parents=True, exist_ok=True)
    source, library = folder / "faulty.c", folder / f"{MODEL_IDENTIFIER}.so"
    source.write_text(SOURCE)
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([shutil.which("gcc") or "gcc", "-shared", "-fPIC", "-O1", f"-I{headers}", str(source),
                    "-o", str(library), "-lm"], check=True, capture_output=True)
    fmu_path = folder / f"{MODEL_IDENTIFIER}.fmu"
    with zipfile.ZipFile(fmu_path, "w") as archive:
        archive.writestr("modelDescription.xml", MODEL_DESCRIPTION)
        archive.write(library, f"binaries/linux64/{MODEL_IDENTIFIER}.so")
    return fmu_path
