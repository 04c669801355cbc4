/* FMI 2.0 adapter over fmu_core: argument checks, the state mask of each function, status mapping. */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_core.h"

#define INSTANCE ((Instance *)c)

/* Every FMI 2.0 function starts with this: a NULL instance, or a call in a state not in MASK, is rejected. */
#define ENTER(FUNCTION, MASK)                                           \
    if (!c) return fmi2Error;                                           \
    if (illegal_call(INSTANCE, FUNCTION, MASK)) return fmi2Error

typedef struct {
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment environment;
    const char *instance_name;
} LogEnvironment;

static void fmi2_log(void *environment, Status status, const char *category, const char *message) {
    LogEnvironment *log = environment;
    log->logger(log->environment, log->instance_name, (fmi2Status)status, category, "%s", message);
}

static fmi2Status not_supported(fmi2Component c, const char *function) {
    log_error(INSTANCE, "%s: not supported: this FMU has no discrete variables, events or input derivatives", function);
    return fmi2Error;
}

/* A status the FMU does not provide: fmi2Discard, as the standard asks, and the instance unchanged. */
static fmi2Status status_unavailable(fmi2Component c, const char *function, fmi2StatusKind kind) {
    log_info(INSTANCE, "%s: status kind %d is not available (doStep never returns fmi2Pending)", function, (int)kind);
    return fmi2Discard;
}

#define NOT_NULL(FUNCTION, POINTER)                                                   \
    if (!(POINTER)) {                                                                 \
        log_error(INSTANCE, FUNCTION ": " #POINTER " is NULL; expected a pointer");   \
        return fmi2Error;                                                             \
    }

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[]) {
    ENTER("fmi2SetDebugLogging", ANY_STATE);
    (void)nCategories;
    (void)categories;
    INSTANCE->logging_on = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    LogEnvironment *log;
    Instance *instance;
    Memory memory;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->logger) return NULL;
    /* the host's allocator for everything the FMU keeps (calloc and free when it gives none) */
    memory.allocate = functions->allocateMemory;
    memory.release = functions->freeMemory;
    if (!memory.allocate || !memory.release) memory.allocate = calloc, memory.release = free;
    if (!instanceName || !*instanceName) {
        functions->logger(functions->componentEnvironment, "?", fmi2Error, "logStatusError",
                          "fmi2Instantiate: instanceName must be a non-empty string");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, INSTANTIATION_TOKEN) != 0) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                          "fmi2Instantiate: fmuGUID = \"%s\"; expected \"%s\"", fmuGUID ? fmuGUID : "(null)",
                          INSTANTIATION_TOKEN);
        return NULL;
    }
    log = memory.allocate(1, sizeof *log);
    if (!log) return NULL;
    log->logger = functions->logger;
    log->environment = functions->componentEnvironment;
    instance = instance_new(instanceName, fmuType == fmi2CoSimulation ? INTERFACE_CO_SIMULATION : INTERFACE_MODEL_EXCHANGE,
                            fmi2_log, log, loggingOn, &memory);
    if (!instance) {
        memory.release(log);
        return NULL;
    }
    log->instance_name = instance->instance_name;
    return instance;
}

void fmi2FreeInstance(fmi2Component c) {
    if (!c) return;
    INSTANCE->memory.release(INSTANCE->log_environment);
    instance_free(INSTANCE);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    ENTER("fmi2SetupExperiment", STATE_INSTANTIATED);
    /* stored here, checked by fmi2EnterInitializationMode */
    if (toleranceDefined) INSTANCE->s.tolerance = tolerance;
    INSTANCE->s.values[VR_TIME] = startTime;
    INSTANCE->s.stop_time = stopTime;
    INSTANCE->s.stop_time_defined = stopTimeDefined;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ENTER("fmi2EnterInitializationMode", STATE_INSTANTIATED);
    return (fmi2Status)enter_initialization(INSTANCE, INSTANCE->s.tolerance, 1, INSTANCE->s.values[VR_TIME],
                                            INSTANCE->s.stop_time, INSTANCE->s.stop_time_defined);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    ENTER("fmi2ExitInitializationMode", STATE_INITIALIZATION_MODE);
    return (fmi2Status)exit_initialization(INSTANCE);
}

fmi2Status fmi2Terminate(fmi2Component c) {
    ENTER("fmi2Terminate", STATE_EVENT_MODE | STATE_CONTINUOUS_TIME_MODE | STATE_STEP_MODE);
    Status status = terminate_events(INSTANCE);
    if (status != STATUS_OK) return (fmi2Status)status;
    INSTANCE->s.state = STATE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    ENTER("fmi2Reset", ANY_STATE);
    instance_reset(INSTANCE);
    return fmi2OK;
}

/* Getters are allowed in the Error state too, for debugging (FMI 2.0, section 2.1.3). */
#define GETTERS (ANY_STATE)

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    ENTER("fmi2GetReal", GETTERS);
    return (fmi2Status)get_float64(INSTANCE, "fmi2GetReal", vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    ENTER("fmi2SetReal", ANY_STATE_BUT_FAILED & ~STATE_TERMINATED);
    return (fmi2Status)set_float64(INSTANCE, "fmi2SetReal", vr, nvr, value);
}

/* Integer and Boolean values are stored as doubles: converted one by one, checked by the core. */
#define DISCRETE_ACCESSORS(GET, SET, TYPE, VARIABLE_TYPE)                                                    \
    fmi2Status GET(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, TYPE value[]) {              \
        ENTER(#GET, GETTERS);                                                                                \
        for (size_t i = 0; i < nvr; i++) {                                                                   \
            double stored;                                                                                   \
            fmi2Status status = (fmi2Status)get_values(INSTANCE, #GET, VARIABLE_TYPE, &vr[i], 1, &stored);  \
            if (status != fmi2OK) return status;                                                             \
            value[i] = (TYPE)stored;                                                                         \
        }                                                                                                    \
        return fmi2OK;                                                                                       \
    }                                                                                                        \
    fmi2Status SET(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const TYPE value[]) {        \
        ENTER(#SET, ANY_STATE_BUT_FAILED & ~STATE_TERMINATED);                                              \
        if (discrete_input_in_continuous_time(INSTANCE, #SET, VARIABLE_TYPE, vr, nvr, "fmi2EnterEventMode"))    \
            return fmi2Error;                                                                                \
        for (size_t i = 0; i < nvr; i++) {                                                                   \
            double stored = VARIABLE_TYPE == VARIABLE_BOOLEAN ? (value[i] != 0) : (double)value[i];          \
            fmi2Status status = (fmi2Status)set_values(INSTANCE, #SET, VARIABLE_TYPE, &vr[i], 1, &stored);  \
            if (status != fmi2OK) return status;                                                             \
        }                                                                                                    \
        return fmi2OK;                                                                                       \
    }
DISCRETE_ACCESSORS(fmi2GetInteger, fmi2SetInteger, fmi2Integer, VARIABLE_INTEGER)
DISCRETE_ACCESSORS(fmi2GetBoolean, fmi2SetBoolean, fmi2Boolean, VARIABLE_BOOLEAN)

/* The model has no String variables: any value reference is wrong. */
#define NO_VARIABLES_OF_TYPE(FUNCTION, TYPE, CONST)                                                        \
    fmi2Status FUNCTION(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, CONST TYPE value[]) { \
        ENTER(#FUNCTION, GETTERS);                                                                         \
        (void)vr;                                                                                          \
        (void)value;                                                                                       \
        if (nvr == 0) return fmi2OK;                                                                       \
        log_error(INSTANCE, #FUNCTION ": vr[0] = %u; this FMU has no variables of type " #TYPE, vr[0]);   \
        return fmi2Error;                                                                                  \
    }
NO_VARIABLES_OF_TYPE(fmi2GetString, fmi2String, )
NO_VARIABLES_OF_TYPE(fmi2SetString, fmi2String, const)

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ENTER("fmi2GetFMUstate", ANY_STATE_BUT_FAILED);
    return (fmi2Status)get_fmu_state(INSTANCE, "fmi2GetFMUstate", FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    ENTER("fmi2SetFMUstate", ANY_STATE_BUT_FAILED);
    return (fmi2Status)set_fmu_state(INSTANCE, "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ENTER("fmi2FreeFMUstate", ANY_STATE);
    free_fmu_state(INSTANCE, FMUstate);
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    ENTER("fmi2SerializedFMUstateSize", ANY_STATE_BUT_FAILED);
    NOT_NULL("fmi2SerializedFMUstateSize", FMUstate);
    return (fmi2Status)serialized_fmu_state_size(INSTANCE, "fmi2SerializedFMUstateSize", size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    ENTER("fmi2SerializeFMUstate", ANY_STATE_BUT_FAILED);
    return (fmi2Status)serialize_fmu_state(INSTANCE, "fmi2SerializeFMUstate", FMUstate, (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size, fmi2FMUstate *FMUstate) {
    ENTER("fmi2DeSerializeFMUstate", ANY_STATE_BUT_FAILED);
    return (fmi2Status)deserialize_fmu_state(INSTANCE, "fmi2DeSerializeFMUstate", (const unsigned char *)serializedState, size, FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    ENTER("fmi2GetDirectionalDerivative", STATE_INITIALIZATION_MODE | STATE_EVENT_MODE | STATE_CONTINUOUS_TIME_MODE |
                                              STATE_STEP_MODE | STATE_TERMINATED);
    return (fmi2Status)directional_derivative(INSTANCE, "fmi2GetDirectionalDerivative", vUnknown_ref, nUnknown,
                                              vKnown_ref, nKnown, dvKnown, dvUnknown);
}

/* ---- Model Exchange ---- */

#define ME_ONLY(FUNCTION)                                                                       \
    if (INSTANCE->interface_type != INTERFACE_MODEL_EXCHANGE) {                                 \
        log_error(INSTANCE, FUNCTION ": Illegal call sequence: only for Model Exchange instances"); \
        return fmi2Error;                                                                       \
    }

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    ENTER("fmi2EnterEventMode", STATE_EVENT_MODE | STATE_CONTINUOUS_TIME_MODE);
    ME_ONLY("fmi2EnterEventMode");
    INSTANCE->s.state = STATE_EVENT_MODE;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    ENTER("fmi2NewDiscreteStates", STATE_EVENT_MODE);
    ME_ONLY("fmi2NewDiscreteStates");
    NOT_NULL("fmi2NewDiscreteStates", eventInfo);
    int states_changed, next_time_defined;
    double next_time;
    /* the whole event iteration in one call: no further call is needed */
    Status status = update_discrete_states(INSTANCE, &states_changed, &next_time_defined, &next_time);
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = states_changed ? fmi2True : fmi2False;
    eventInfo->nextEventTimeDefined = next_time_defined ? fmi2True : fmi2False;
    eventInfo->nextEventTime = next_time;
    return (fmi2Status)status;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    ENTER("fmi2EnterContinuousTimeMode", STATE_EVENT_MODE);
    ME_ONLY("fmi2EnterContinuousTimeMode");
    INSTANCE->s.state = STATE_CONTINUOUS_TIME_MODE;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    ENTER("fmi2CompletedIntegratorStep", STATE_CONTINUOUS_TIME_MODE);
    (void)noSetFMUStatePriorToCurrentPoint;
    NOT_NULL("fmi2CompletedIntegratorStep", enterEventMode);
    NOT_NULL("fmi2CompletedIntegratorStep", terminateSimulation);
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    ENTER("fmi2SetTime", STATE_EVENT_MODE | STATE_CONTINUOUS_TIME_MODE);
    ME_ONLY("fmi2SetTime");
    return (fmi2Status)set_time(INSTANCE, time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    ENTER("fmi2SetContinuousStates", STATE_CONTINUOUS_TIME_MODE);
    return (fmi2Status)set_continuous_states(INSTANCE, "fmi2SetContinuousStates", x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    ENTER("fmi2GetDerivatives", STATE_INITIALIZATION_MODE | STATE_EVENT_MODE | STATE_CONTINUOUS_TIME_MODE | STATE_TERMINATED);
    return (fmi2Status)get_derivatives(INSTANCE, "fmi2GetDerivatives", derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    ENTER("fmi2GetEventIndicators", STATE_INITIALIZATION_MODE | STATE_EVENT_MODE | STATE_CONTINUOUS_TIME_MODE | STATE_TERMINATED);
    return (fmi2Status)get_event_indicators(INSTANCE, "fmi2GetEventIndicators", eventIndicators, ni);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    ENTER("fmi2GetContinuousStates", STATE_INITIALIZATION_MODE | STATE_EVENT_MODE | STATE_CONTINUOUS_TIME_MODE |
                                         STATE_TERMINATED | STATE_FAILED);
    return (fmi2Status)get_continuous_states(INSTANCE, "fmi2GetContinuousStates", x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    ENTER("fmi2GetNominalsOfContinuousStates", ANY_STATE_BUT_FAILED);
    return (fmi2Status)get_nominals(INSTANCE, "fmi2GetNominalsOfContinuousStates", x_nominal, nx);
}

/* ---- Co-Simulation ---- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    ENTER("fmi2SetRealInputDerivatives", STATE_INSTANTIATED | STATE_INITIALIZATION_MODE | STATE_STEP_MODE);
    (void)vr, (void)nvr, (void)order, (void)value;
    return not_supported(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    ENTER("fmi2GetRealOutputDerivatives", STATE_STEP_MODE | STATE_TERMINATED);
    (void)vr, (void)nvr, (void)order, (void)value;
    return not_supported(c, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    ENTER("fmi2DoStep", STATE_STEP_MODE);
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    if (INSTANCE->interface_type != INTERFACE_CO_SIMULATION) {
        log_error(INSTANCE, "fmi2DoStep: Illegal call sequence: only for Co-Simulation instances");
        return fmi2Error;
    }
    return (fmi2Status)do_step(INSTANCE, currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    ENTER("fmi2CancelStep", STATE_STEP_MODE);
    log_error(INSTANCE, "fmi2CancelStep: doStep never returns fmi2Pending, so there is no step to cancel");
    return fmi2Error;
}

/* The status functions answer in the Error state too: a master asks them after a failed step. */
#define STATUS_STATES (STATE_STEP_MODE | STATE_TERMINATED | STATE_FAILED)

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    ENTER("fmi2GetStatus", STATUS_STATES);
    NOT_NULL("fmi2GetStatus", value);
    return status_unavailable(c, "fmi2GetStatus", s);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    ENTER("fmi2GetRealStatus", STATUS_STATES);
    NOT_NULL("fmi2GetRealStatus", value);
    if (s == fmi2LastSuccessfulTime) {
        *value = INSTANCE->s.values[VR_TIME];
        return fmi2OK;
    }
    return status_unavailable(c, "fmi2GetRealStatus", s);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    ENTER("fmi2GetIntegerStatus", STATUS_STATES);
    NOT_NULL("fmi2GetIntegerStatus", value);
    return status_unavailable(c, "fmi2GetIntegerStatus", s);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    ENTER("fmi2GetBooleanStatus", STATUS_STATES);
    NOT_NULL("fmi2GetBooleanStatus", value);
    if (s == fmi2Terminated) {
        *value = INSTANCE->assertion_failed ? fmi2True : fmi2False;
        return fmi2OK;
    }
    return status_unavailable(c, "fmi2GetBooleanStatus", s);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    ENTER("fmi2GetStringStatus", STATUS_STATES);
    NOT_NULL("fmi2GetStringStatus", value);
    return status_unavailable(c, "fmi2GetStringStatus", s);
}
