"""Behaviour of the generic FMI wrapper through fmpy's low-level API: call order, access rules,
FMU state, tolerance and step size."""
from ctypes import byref

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, addLoggerProxy, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
from fmpy.fmi3 import FMU3Slave

from validation import truth

STATES = truth.STATE_NAMES  # the suite's state order, SI units


class Plant:
    """One Co-Simulation instance of a plant FMU, its log captured, variables by name."""

    def __init__(self, path, fmi_version, guid=None):
        description = read_model_description(str(path))
        self.fmi_version = fmi_version
        self.refs = {v.name: v.valueReference for v in description.modelVariables}
        self.log: list[str] = []
        slave_class = FMU2Slave if fmi_version == 2 else FMU3Slave
        self.fmu = slave_class(guid=guid or description.guid, unzipDirectory=extract(str(path)),
                               modelIdentifier=description.coSimulation.modelIdentifier, instanceName="test")
        if fmi_version == 2:
            callbacks = fmi2CallbackFunctions()
            callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, category, message:
                                                      self.log.append(message.decode()))
            callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            addLoggerProxy(byref(callbacks))
            self.fmu.instantiate(callbacks=callbacks)
        else:
            self.fmu.instantiate(logMessage=lambda env, status, category, message: self.log.append(message.decode()))

    def set(self, **values):
        setter = self.fmu.setReal if self.fmi_version == 2 else self.fmu.setFloat64
        setter([self.refs[n] for n in values], list(values.values()))

    def get(self, *names):
        getter = self.fmu.getReal if self.fmi_version == 2 else self.fmu.getFloat64
        return np.array(getter([self.refs[n] for n in names]))

    def initialise(self, tolerance=None, stop_time=None):
        if self.fmi_version == 2:
            self.fmu.setupExperiment(tolerance=tolerance, startTime=0.0, stopTime=stop_time)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(tolerance=tolerance, startTime=0.0, stopTime=stop_time)
        self.fmu.exitInitializationMode()

    def run(self, stop, step):
        t = 0.0
        for k in range(int(round(stop / step))):
            self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step)
            t = (k + 1) * step
        return t


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def plant(request, plant_fmus):
    instance = Plant(plant_fmus["inverted", request.param], request.param)
    yield instance
    instance.fmu.freeInstance()


def test_do_step_before_initialisation_is_an_illegal_call(plant):
    with pytest.raises(FMICallException):
        plant.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
    assert any("DoStep: Illegal call sequence: not allowed in state Instantiated" in m for m in plant.log)


def test_parameter_cannot_be_set_after_initialisation(plant):
    plant.initialise()
    with pytest.raises(FMICallException):
        plant.set(m1=3.0)
    assert any("variable m1" in m and "cannot be set in state StepMode" in m for m in plant.log)


def test_calculated_variable_cannot_be_set(plant):
    with pytest.raises(FMICallException):
        plant.set(totalEnergy=1.0)
    assert any("variable totalEnergy" in m for m in plant.log)


def test_unknown_value_reference_names_the_range(plant):
    with pytest.raises(FMICallException):
        (plant.fmu.getReal if plant.fmi_version == 2 else plant.fmu.getFloat64)([9999])
    assert any("9999 is not a value reference" in m for m in plant.log)


def test_wrong_instantiation_token_is_refused(plant_fmus):
    with pytest.raises(Exception, match="[Ff]ailed to instantiate"):
        Plant(plant_fmus["inverted", 2], 2, guid="{00000000-0000-0000-0000-000000000000}")


def test_parameters_and_start_values_are_set_before_initialisation(plant):
    plant.set(m2=0.5, l1=0.7, theta1=0.4, omega2=-1.0)
    plant.initialise()
    p = truth.PlantParameters(m2=0.5, l1=0.7)
    state = [0.0, 0.4, 0.0, 0.0, 0.0, -1.0]
    np.testing.assert_allclose(plant.get(*STATES), state)
    # the same closed form evaluated in C and in numpy: a few roundings apart
    assert plant.get("totalEnergy")[0] == pytest.approx(truth.energies(state, p)[2], rel=1e-13)


def test_fmu_state_restores_the_trajectory(plant):
    """Get the state at 1 s, run on to 2 s, restore, run again: bit-identical results."""
    plant.set(theta1=0.3)
    plant.initialise()
    plant.run(1.0, 0.05)
    saved = plant.fmu.getFMUState() if plant.fmi_version == 3 else plant.fmu.getFMUstate()
    for k in range(20):
        plant.fmu.doStep(currentCommunicationPoint=1.0 + k * 0.05, communicationStepSize=0.05)
    first = plant.get(*STATES)
    (plant.fmu.setFMUState if plant.fmi_version == 3 else plant.fmu.setFMUstate)(saved)
    for k in range(20):
        plant.fmu.doStep(currentCommunicationPoint=1.0 + k * 0.05, communicationStepSize=0.05)
    np.testing.assert_array_equal(plant.get(*STATES), first)


def test_serialized_fmu_state_restores_the_trajectory(plant):
    """Serialise the state at 0.5 s, run on, deserialise into the instance: the same continuation."""
    fmi3 = plant.fmi_version == 3
    plant.set(theta1=0.3)
    plant.initialise()
    plant.run(0.5, 0.05)
    state = plant.fmu.getFMUState() if fmi3 else plant.fmu.getFMUstate()
    serialized = plant.fmu.serializeFMUState(state) if fmi3 else plant.fmu.serializeFMUstate(state)
    for k in range(10):
        plant.fmu.doStep(currentCommunicationPoint=0.5 + k * 0.05, communicationStepSize=0.05)
    first = plant.get(*STATES)
    restored = plant.fmu.deserializeFMUState(serialized) if fmi3 else plant.fmu.deSerializeFMUstate(serialized)
    (plant.fmu.setFMUState if fmi3 else plant.fmu.setFMUstate)(restored)
    for k in range(10):
        plant.fmu.doStep(currentCommunicationPoint=0.5 + k * 0.05, communicationStepSize=0.05)
    np.testing.assert_array_equal(plant.get(*STATES), first)


def test_error_shrinks_with_the_tolerance_given_at_setup(plant_fmus):
    """Error control: at tolerance 1e-6 and 1e-10 the error against the 1e-12 reference scales down."""
    reference = truth.simulate(truth.PlantParameters(), [0, 0.5, 0, 0, 0, 0], [0.0, 2.0])[-1]
    errors = []
    for tolerance in (1e-6, 1e-10):
        plant = Plant(plant_fmus["inverted", 2], 2)
        plant.set(theta1=0.5)
        plant.initialise(tolerance=tolerance)
        plant.run(2.0, 0.5)
        errors.append(np.abs(plant.get(*STATES) - reference).max())
        plant.fmu.freeInstance()
    # a fifth-order method under error control: 4 decades of tolerance give at least 2 decades of error
    assert errors[1] < errors[0] / 100
    assert errors[1] < 1e-6


@pytest.mark.parametrize("step", [1e-3, 0.0137, 0.5, 2.0], ids=str)
def test_any_communication_step_lands_on_the_same_solution(plant_fmus, step):
    reference = truth.simulate(truth.PlantParameters(configuration="gantry"), [0, 0.5, 0.2, 0, 0, 0], [0.0, 2.0])[-1]
    plant = Plant(plant_fmus["gantry", 2], 2)
    plant.set(theta1=0.5, theta2=0.2)
    plant.initialise(tolerance=1e-10)
    steps = int(np.floor(2.0 / step + 1e-9))
    t = plant.run(steps * step, step)
    if t < 2.0 - 1e-12:
        plant.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=2.0 - t)
    # the integrator lands on every communication point exactly; tolerance 1e-10 gives ~1e-8 here
    np.testing.assert_allclose(plant.get(*STATES), reference, atol=1e-7)
    plant.fmu.freeInstance()


def test_non_finite_input_is_rejected(plant):
    plant.initialise()
    with pytest.raises(FMICallException):
        plant.set(F=float("nan"))
    assert any("expected a finite number" in m for m in plant.log)
