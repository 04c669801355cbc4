"""Behaviour of the generic FMI wrapper through fmpy's low-level API: call order, access rules,
FMU state, directional derivatives, status queries, tolerance and step size."""
import struct
import zlib
from ctypes import byref, c_double, c_size_t, c_uint, c_void_p, cast, create_string_buffer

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

    def __init__(self, path, fmi_version, guid=None, allocate=calloc, release=free):
        self.path = path
        self.description = description = read_model_description(str(path))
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
            callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(allocate)
            callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(release)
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

    def run(self, stop, step, start=0.0):
        t = start
        for k in range(int(round((stop - start) / step))):
            self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step)
            t = start + (k + 1) * step
        return t

    def call(self, function, *args):
        """The raw status of an FMI function of this FMU, for arguments fmpy's wrappers never pass (NULL)."""
        prefix = "fmi2" if self.fmi_version == 2 else "fmi3"
        return getattr(self.fmu.dll, prefix + function)(self.fmu.component, *args)

    def get_state(self):
        return self.fmu.getFMUstate() if self.fmi_version == 2 else self.fmu.getFMUState()

    def set_state(self, state):
        (self.fmu.setFMUstate if self.fmi_version == 2 else self.fmu.setFMUState)(state)

    def serialize(self, state):
        return self.fmu.serializeFMUstate(state) if self.fmi_version == 2 else self.fmu.serializeFMUState(state)

    def deserialize(self, data):
        return self.fmu.deSerializeFMUstate(data) if self.fmi_version == 2 else self.fmu.deserializeFMUState(data)

    def directional_derivative(self, unknowns, knowns, seed):
        return np.array(self.fmu.getDirectionalDerivative([self.refs[n] for n in unknowns],
                                                          [self.refs[n] for n in knowns], list(seed)))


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


# ---- status queries, the Error state, FMI 3 modes, NULL arguments, the host's allocator ----

DISCARD, ERROR = 2, 3  # fmi2Status / fmi3Status


def test_unavailable_status_kinds_are_discarded_and_the_instance_goes_on(plant_fmus):
    """FMI 2.0 section 4.2.3: a status that is not available gives fmi2Discard (not fmi2Error)."""
    from fmpy.fmi2 import fmi2DoStepStatus, fmi2LastSuccessfulTime, fmi2PendingStatus, fmi2Terminated

    plant = Plant(plant_fmus["inverted", 2], 2)
    plant.initialise()
    plant.run(0.1, 0.05)
    for query, kind in ((plant.fmu.getStatus, fmi2DoStepStatus), (plant.fmu.getIntegerStatus, fmi2DoStepStatus),
                        (plant.fmu.getStringStatus, fmi2PendingStatus), (plant.fmu.getRealStatus, fmi2DoStepStatus),
                        (plant.fmu.getBooleanStatus, fmi2DoStepStatus)):
        with pytest.raises(FMICallException) as raised:
            query(kind)
        assert raised.value.status == DISCARD, query.__name__
    assert plant.fmu.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(0.1, abs=1e-15)
    assert plant.fmu.getBooleanStatus(fmi2Terminated) == 0
    plant.run(0.2, 0.05, start=0.1)  # Discard left the instance in Step Mode
    plant.fmu.freeInstance()


def test_getters_answer_in_the_error_state(plant):
    """After a failed call a master may read the values for debugging (FMI 2.0 2.1.3, FMI 3.0 2.3.1)."""
    plant.set(theta1=0.3)
    plant.initialise()
    plant.run(0.2, 0.05)
    before = plant.get(*STATES, "totalEnergy")
    with pytest.raises(FMICallException):  # a step from the wrong time is an error
        plant.fmu.doStep(currentCommunicationPoint=5.0, communicationStepSize=0.05)
    np.testing.assert_array_equal(plant.get(*STATES, "totalEnergy"), before)
    with pytest.raises(FMICallException):  # and the instance is in its Error state
        plant.fmu.doStep(currentCommunicationPoint=0.2, communicationStepSize=0.05)
    assert any("not allowed in state Error" in m for m in plant.log)


def test_fmi3_co_simulation_refuses_event_mode_it_does_not_declare(plant_fmus):
    path = plant_fmus["inverted", 3]
    description = read_model_description(str(path))
    assert description.coSimulation.hasEventMode in (None, False)
    log = []
    fmu = FMU3Slave(guid=description.guid, unzipDirectory=extract(str(path)),
                    modelIdentifier=description.coSimulation.modelIdentifier, instanceName="test")
    with pytest.raises(Exception, match="[Ff]ailed to instantiate"):
        fmu.instantiate(eventModeUsed=True, logMessage=lambda env, status, category, message:
                        log.append(message.decode()))
    assert any("eventModeUsed = true" in m for m in log)


def test_fmi3_event_and_step_mode_only_where_the_interface_has_them(plant_fmus):
    from fmpy.fmi3 import FMU3Model

    cs = Plant(plant_fmus["inverted", 3], 3)
    cs.initialise()
    with pytest.raises(FMICallException):  # Co-Simulation without eventModeUsed has no Event Mode
        cs.fmu.enterEventMode()
    assert any("fmi3EnterEventMode: Illegal call sequence" in m for m in cs.log)
    cs.run(0.05, 0.05)  # refused, not failed
    cs.fmu.freeInstance()

    path = plant_fmus["inverted", 3]
    description = read_model_description(str(path))
    log = []
    me = FMU3Model(guid=description.guid, unzipDirectory=extract(str(path)),
                   modelIdentifier=description.modelExchange.modelIdentifier, instanceName="me")
    me.instantiate(logMessage=lambda env, status, category, message: log.append(message.decode()))
    me.enterInitializationMode()
    me.exitInitializationMode()  # Model Exchange: Event Mode
    assert me.dll.fmi3EnterStepMode(me.component) == ERROR  # fmpy wraps it for Co-Simulation only
    assert any("fmi3EnterStepMode: Illegal call sequence: only for Co-Simulation" in m for m in log)
    me.enterContinuousTimeMode()  # still usable
    me.enterEventMode()
    me.freeInstance()


@pytest.mark.parametrize("fmi_version", [2, 3], ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("case", ["directional seed", "directional sensitivity", "state size", "deserialize bytes",
                                  "deserialize state", "get state"])
def test_null_arguments_are_refused_without_harm(plant_fmus, fmi_version, case):
    plant = Plant(plant_fmus["inverted", fmi_version], fmi_version)
    plant.initialise()
    vr = (c_uint * 1)(plant.refs["theta1"])
    value = (c_double * 1)(1.0)
    state = plant.get_state()
    size = c_size_t(0)
    fmi3 = fmi_version == 3
    directional = (lambda seed, sensitivity: plant.call("GetDirectionalDerivative", vr, 1, vr, 1, seed, 1, sensitivity, 1)
                   if fmi3 else plant.call("GetDirectionalDerivative", vr, 1, vr, 1, seed, sensitivity))
    assert plant.call("SerializedFMU" + ("State" if fmi3 else "state") + "Size", state, byref(size)) == 0
    deserialize = "DeserializeFMUState" if fmi3 else "DeSerializeFMUstate"
    byte_pointer = getattr(plant.fmu.dll, f"fmi{fmi_version}{deserialize}").argtypes[1]
    data = cast(create_string_buffer(plant.serialize(state)), byte_pointer)
    calls = {
        "directional seed": lambda: directional(None, value),
        "directional sensitivity": lambda: directional(value, None),
        "state size": lambda: plant.call("SerializedFMU" + ("State" if fmi3 else "state") + "Size", state, None),
        "deserialize bytes": lambda: plant.call(deserialize, None, size.value, byref(c_void_p())),
        "deserialize state": lambda: plant.call(deserialize, data, size.value, None),
        "get state": lambda: plant.call("GetFMUState" if fmi3 else "GetFMUstate", None),
    }
    assert calls[case]() == ERROR
    assert any("NULL" in m for m in plant.log), plant.log
    plant.run(0.1, 0.05)  # refused, not failed
    plant.fmu.freeInstance()


def test_fmi2_memory_comes_from_the_hosts_allocator(plant_fmus):
    """Everything the FMU keeps is allocated with allocateMemory and given back with freeMemory."""
    from fmpy.fmi2 import calloc as libc_calloc, free as libc_free

    held: set[int] = set()
    allocations = []

    def allocate(count, size):
        address = libc_calloc(count, size)
        held.add(address)
        allocations.append(count * size)
        return address

    def release(address):
        if address:
            held.remove(address)  # a pointer the host never gave out raises here
            libc_free(address)

    plant = Plant(plant_fmus["inverted", 2], 2, allocate=allocate, release=release)
    assert allocations, "fmi2Instantiate allocated nothing through allocateMemory"
    plant.initialise()
    instance_blocks = len(held)
    state = plant.get_state()
    assert len(held) == instance_blocks + 1
    restored = plant.deserialize(plant.serialize(state))
    plant.set_state(restored)
    plant.fmu.freeFMUstate(state)
    plant.fmu.freeFMUstate(restored)
    assert len(held) == instance_blocks
    plant.fmu.freeInstance()
    assert not held, f"{len(held)} blocks not given back"


# ---- directional derivatives ----

def _initial_unknowns(description):
    """{InitialUnknown name: names of the knowns it depends on} from the model description."""
    return {u.variable.name: [d.name for d in u.dependencies] for u in description.initialUnknowns}


@pytest.mark.parametrize("fmi_version", [2, 3], ids=["fmi2", "fmi3"])
def test_directional_derivatives_in_initialization_mode_match_central_differences(plant_fmus, fmi_version):
    """Every InitialUnknown with respect to every known it depends on — parameters such as g too."""
    plant = Plant(plant_fmus["inverted", fmi_version], fmi_version)
    at = {"theta1": 0.4, "theta2": -0.3, "omega1": 0.7, "v": 0.2, "F": 1.5, "m2": 0.8, "l1": 1.2, "g": 9.81}
    plant.set(**at)
    if fmi_version == 2:
        plant.fmu.setupExperiment(startTime=0.0)
        plant.fmu.enterInitializationMode()
    else:
        plant.fmu.enterInitializationMode(startTime=0.0)
    dependencies = _initial_unknowns(plant.description)
    unknowns = sorted(dependencies)
    knowns = sorted({k for ks in dependencies.values() for k in ks})
    assert {"g", "m1", "l2", "theta1", "F"} <= set(knowns)
    for known in knowns:
        exact = plant.directional_derivative(unknowns, [known], [1.0])
        value = plant.get(known)[0]
        h = 1e-5 * max(1.0, abs(value))
        plant.set(**{known: value + h})
        upper = plant.get(*unknowns)
        plant.set(**{known: value - h})
        lower = plant.get(*unknowns)
        plant.set(**{known: value})
        central = (upper - lower) / (2 * h)
        # central differences: truncation ~h^2 f''' ~ 1e-10, rounding ~eps |f| / h ~ 1e-10 (|f| ~ 1e2)
        np.testing.assert_allclose(exact, central, rtol=1e-6, atol=1e-6, err_msg=f"d/d{known}")
        independent = [u for u in unknowns if known not in dependencies[u]]
        assert not np.any(exact[[unknowns.index(u) for u in independent]]), known
    plant.fmu.exitInitializationMode()
    plant.fmu.freeInstance()


def test_unsupported_directional_derivative_is_refused_and_the_instance_goes_on(plant):
    """Outside Initialization Mode parameters are no knowns (FMI: Derivatives/Outputs depend on states
    and inputs): the request is an error, but the instance stays usable."""
    plant.initialise()
    with pytest.raises(FMICallException):
        plant.directional_derivative(["der(omega1)"], ["g"], [1.0])
    assert any("known g" in m and "only in Initialization Mode" in m for m in plant.log)
    with pytest.raises(FMICallException):
        plant.directional_derivative(["der(omega1)"], ["totalEnergy"], [1.0])
    plant.run(0.1, 0.05)
    assert plant.directional_derivative(["der(omega1)"], ["omega1"], [1.0]).shape == (1,)


# ---- FMU state: everything the continuation depends on, a header and a checksum ----

HEADER_BYTES = 8 + 4 + 4 + 8 + 64  # format token, format version, variable count, size, instantiation token


def test_state_carries_tolerance_and_stop_time_into_another_instance(plant):
    """Two instances, set up with tolerances 1e-3 and 1e-12 and different stop times, continue from
    one serialised state identically, and the second one keeps the first one's stop time."""
    plant.set(theta1=0.5)
    plant.initialise(tolerance=1e-3, stop_time=1.0)
    plant.run(0.5, 0.05)
    data = plant.serialize(plant.get_state())
    other = Plant(plant.path, plant.fmi_version)
    other.initialise(tolerance=1e-12)
    other.set_state(other.deserialize(data))
    plant.run(1.0, 0.05, start=0.5)
    other.run(1.0, 0.05, start=0.5)
    np.testing.assert_array_equal(other.get(*STATES), plant.get(*STATES))
    with pytest.raises(FMICallException):
        other.fmu.doStep(currentCommunicationPoint=1.0, communicationStepSize=0.05)
    assert any("past stopTime = 1" in m for m in other.log)
    other.fmu.freeInstance()


def _sealed(payload: bytes) -> bytes:
    """A serialised state with its checksum: the CRC-32 of all bytes before it, computed here by
    zlib (the reference implementation of the checksum the FMU claims to write)."""
    return payload + struct.pack("=I", zlib.crc32(payload))


def _damaged(data: bytes, n_variables: int, n_states: int, theta1: int) -> dict[str, tuple[bytes, str]]:
    """Damaged copies of a serialised state, each with the message it must be refused with.

    Layout: header, the values (by value reference), the states' start values, step-size hint,
    tolerance, stop time, three int32 flags (stop time defined, mode, outputs valid), CRC-32;
    ``theta1`` is the value reference of the state whose value one case damages.
    The cases behind the checksum are sealed again with a correct one, so that they reach (and
    test) the checks of the state's content, a last defence against a state that a program, not
    the storage, got wrong.
    """
    values = HEADER_BYTES
    doubles_end = values + 8 * (n_variables + n_states + 3)
    mode = doubles_end + 4
    payload = data[:-4]
    assert data == _sealed(payload), "the FMU's checksum is not zlib's CRC-32 of the bytes before it"

    def replaced(offset, new, seal=True):
        damaged = payload[:offset] + new + payload[offset + len(new):]
        return _sealed(damaged) if seal else damaged + data[-4:]

    def flipped(offset):
        return payload[:offset] + bytes([payload[offset] ^ 0x01]) + payload[offset + 1:] + data[-4:]

    token_start = 8 + 4 + 4 + 8 + 1  # the token is "{...}": change its first hex digit
    other_digit = b"0" if data[token_start:token_start + 1] != b"0" else b"1"
    return {
        "another build": (replaced(token_start, other_digit), "serialised by another FMU"),
        "not a state": (replaced(0, b"XXXX"), "no format token"),
        "newer format": (replaced(8, struct.pack("=I", 99)), "format version 99"),
        "truncated": (data[:-8], "the state is truncated"),
        "one byte of a value flipped": (flipped(values + 8 * theta1 + 3), "checksum mismatch"),
        "checksum flipped": (payload + bytes([data[-4] ^ 0x80]) + data[-3:], "checksum mismatch"),
        "NaN value": (replaced(values + 8, struct.pack("=d", float("nan"))), "expected a finite number"),
        "NaN start value": (replaced(values + 8 * n_variables, struct.pack("=d", float("nan"))),
                            "start value of"),
        "unknown mode": (replaced(mode, struct.pack("=i", 12345)), "mode is 12345"),
        "negative tolerance": (replaced(values + 8 * (n_variables + n_states + 1), struct.pack("=d", -1.0)),
                               "damaged"),
    }


@pytest.mark.parametrize("damage", ["another build", "not a state", "newer format", "truncated",
                                    "one byte of a value flipped", "checksum flipped", "NaN value", "NaN start value",
                                    "unknown mode", "negative tolerance"])
def test_foreign_or_damaged_state_is_refused_and_the_instance_goes_on(plant, damage):
    plant.initialise()
    n_states = len(plant.description.derivatives)
    damaged, message = _damaged(plant.serialize(plant.get_state()), _n_variables(plant), n_states,
                               plant.refs["theta1"])[damage]
    with pytest.raises(FMICallException):
        plant.deserialize(damaged)
    assert any(message in m for m in plant.log), plant.log
    plant.run(0.1, 0.05)


def _n_variables(plant):
    """N_VARIABLES of the C core: every model variable, plus time, which FMI 2 does not list."""
    return len(plant.description.modelVariables) + (plant.fmi_version == 2)
