"""FMI function families that docs/fmi-conformance.md lists and no other test drives directly:
the Model Exchange state vector, early return, terminate and reset, on the compiler's
DerivedParameters FMU (der(phi) = w, der(w) = -g/L sin(phi), phi(start = 2*phi0))."""
from ctypes import c_double

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model
from fmpy.fmi3 import FMU3Model, FMU3Slave

from test_fmu_wrapper import Plant
from test_modelica_compiler import compiler_fmus  # noqa: F401 (the fixture)

VERSIONS = [2, 3]


def model_exchange(path, version):
    description = read_model_description(str(path))
    model_class = FMU2Model if version == 2 else FMU3Model
    fmu = model_class(guid=description.guid, unzipDirectory=extract(str(path)),
                      modelIdentifier=description.modelExchange.modelIdentifier, instanceName="conformance")
    fmu.instantiate()
    if version == 2:
        fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, description


@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_model_exchange_state_vector_derivatives_and_nominals(compiler_fmus, version):
    """The states in declaration order (phi = 2*phi0 = 0.4, w = 0), derivatives at states set by
    setContinuousStates against the equations (exact: the same two floating-point operations), and
    nominal 1 (none declared); a wrong length is refused naming the expected one."""
    fmu, _ = model_exchange(compiler_fmus[("DerivedParameters", version)], version)
    fmu.enterContinuousTimeMode()
    states, derivatives, nominals = (c_double * 2)(), (c_double * 2)(), (c_double * 2)()
    fmu.getContinuousStates(states, 2)
    assert list(states) == [0.4, 0.0]
    fmu.setContinuousStates((c_double * 2)(0.7, -0.3), 2)
    (fmu.getDerivatives if version == 2 else fmu.getContinuousStateDerivatives)(derivatives, 2)
    assert list(derivatives) == [-0.3, pytest.approx(-9.81 / 2 * np.sin(0.7), rel=1e-15)]
    fmu.getNominalsOfContinuousStates(nominals, 2)
    assert list(nominals) == [1.0, 1.0]
    with pytest.raises(FMICallException):
        fmu.getContinuousStates((c_double * 3)(), 3)
    fmu.terminate()
    fmu.freeInstance()


def test_fmi3_do_step_never_returns_early(compiler_fmus):
    """The FMU declares no early return: even with earlyReturnAllowed, each doStep reaches its
    end (lastSuccessfulTime is the end of the step, bit for bit) and says it did not return early."""
    path = compiler_fmus[("DerivedParameters", 3)]
    description = read_model_description(str(path))
    slave = FMU3Slave(guid=description.guid, unzipDirectory=extract(str(path)),
                      modelIdentifier=description.coSimulation.modelIdentifier, instanceName="early")
    slave.instantiate(earlyReturnAllowed=True)
    slave.enterInitializationMode(startTime=0.0)
    slave.exitInitializationMode()
    for step in range(3):
        _, terminate, early_return, last_successful_time = slave.doStep(
            currentCommunicationPoint=0.25 * step, communicationStepSize=0.25)
        assert (terminate, early_return, last_successful_time) == (False, False, 0.25 * (step + 1))
    slave.terminate()
    slave.freeInstance()


@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_terminated_instance_answers_getters_and_refuses_steps(compiler_fmus, version):
    """After terminate the values at the end stay readable; doStep is an illegal call, logged."""
    plant = Plant(compiler_fmus[("DerivedParameters", version)], version)
    plant.initialise()
    plant.run(0.5, 0.25)
    before = plant.get("phi", "w")
    plant.fmu.terminate()
    np.testing.assert_array_equal(plant.get("phi", "w"), before)
    with pytest.raises(FMICallException):
        plant.fmu.doStep(currentCommunicationPoint=0.5, communicationStepSize=0.25)
    assert any("Illegal call sequence" in m for m in plant.log), plant.log
    plant.fmu.freeInstance()


@pytest.mark.parametrize("version", VERSIONS, ids=["fmi2", "fmi3"])
def test_reset_returns_to_the_start_values_and_the_instance_runs_again(compiler_fmus, version):
    """reset after a run: the start values of the model description again (phi0 = 0.2, so phi
    starts at 0.4, not at the 0.6 of the phi0 = 0.3 set before), and a second run from there."""
    plant = Plant(compiler_fmus[("DerivedParameters", version)], version)
    plant.set(phi0=0.3)
    plant.initialise()
    plant.run(0.5, 0.25)
    plant.fmu.reset()
    assert plant.get("phi0")[0] == 0.2
    plant.initialise()
    assert plant.get("phi")[0] == 0.4
    plant.run(0.5, 0.25)
    plant.fmu.freeInstance()
