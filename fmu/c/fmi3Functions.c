/* FMI 3.0 adapter over fmu_core: argument checks, the state mask of each function, status mapping. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "fmu_core.h"

#define INSTANCE ((Instance *)instance)

/* Every FMI 3.0 function starts with this: a NULL instance, or a call in a state not in MASK, is rejected. */
#define ENTER(FUNCTION, MASK)                                           \
    if (!instance) return fmi3Error;                                    \
    if (illegal_call(INSTANCE, FUNCTION, MASK)) return fmi3Error

typedef struct {
    fmi3LogMessageCallback log_message;
    fmi3InstanceEnvironment environment;
} LogEnvironment;

static void fmi3_log(void *environment, Status status, const char *category, const char *message) {
    LogEnvironment *log = environment;
    if (log->log_message) log->log_message(log->environment, (fmi3Status)status, category, message);
}

static fmi3Status not_supported(fmi3Instance instance, const char *function) {
    log_error(INSTANCE, "%s: not supported: this FMU has no clocks, events or discrete variables", function);
    return fmi3Error;
}

#define NOT_NULL(FUNCTION, POINTER)                                                   \
    if (!(POINTER)) {                                                                 \
        log_error(INSTANCE, FUNCTION ": " #POINTER " is NULL; expected a pointer");   \
        return fmi3Error;                                                             \
    }

/* Only Model Exchange has Event and Continuous-Time Mode here: Co-Simulation declares no hasEventMode. */
#define MODEL_EXCHANGE_ONLY(FUNCTION)                                                               \
    if (INSTANCE->interface_type != INTERFACE_MODEL_EXCHANGE) {                                     \
        log_error(INSTANCE, FUNCTION ": Illegal call sequence: only for Model Exchange instances"); \
        return fmi3Error;                                                                           \
    }

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    ENTER("fmi3SetDebugLogging", ANY_STATE);
    (void)nCategories, (void)categories;
    INSTANCE->logging_on = loggingOn;
    return fmi3OK;
}

static fmi3Instance instantiate(fmi3String instanceName, fmi3String instantiationToken, fmi3Boolean loggingOn,
                                fmi3InstanceEnvironment environment, fmi3LogMessageCallback logMessage,
                                InterfaceType type) {
    LogEnvironment *log;
    Instance *instance;
    if (!instanceName || !*instanceName) {
        if (logMessage) logMessage(environment, fmi3Error, "logStatusError", "instanceName must be a non-empty string");
        return NULL;
    }
    if (!instantiationToken || strcmp(instantiationToken, INSTANTIATION_TOKEN) != 0) {
        if (logMessage) {
            char message[512];
            snprintf(message, sizeof message, "instantiationToken = \"%s\"; expected \"%s\"",
                     instantiationToken ? instantiationToken : "(null)", INSTANTIATION_TOKEN);
            logMessage(environment, fmi3Error, "logStatusError", message);
        }
        return NULL;
    }
    log = malloc(sizeof *log);
    if (!log) return NULL;
    log->log_message = logMessage;
    log->environment = environment;
    instance = instance_new(instanceName, type, fmi3_log, log, loggingOn, NULL);
    if (!instance) free(log);
    return instance;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath, (void)visible;
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment, logMessage,
                       INTERFACE_MODEL_EXCHANGE);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath, (void)visible, (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables, (void)nRequiredIntermediateVariables, (void)intermediateUpdate;
    if (eventModeUsed) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: eventModeUsed = true, but this FMU's Co-Simulation has no "
                       "Event Mode (hasEventMode is not declared)");
        return NULL;
    }
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment, logMessage,
                       INTERFACE_CO_SIMULATION);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   instanceName ? "Scheduled Execution is not supported by this FMU" : "instanceName is NULL");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    if (!instance) return;
    free(INSTANCE->log_environment);
    instance_free(INSTANCE);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    ENTER("fmi3EnterInitializationMode", STATE_INSTANTIATED);
    return (fmi3Status)enter_initialization(INSTANCE, tolerance, toleranceDefined, startTime, stopTime, stopTimeDefined);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    ENTER("fmi3ExitInitializationMode", STATE_INITIALIZATION_MODE);
    return (fmi3Status)exit_initialization(INSTANCE);
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    ENTER("fmi3EnterEventMode", STATE_CONTINUOUS_TIME_MODE);
    MODEL_EXCHANGE_ONLY("fmi3EnterEventMode");
    INSTANCE->s.state = STATE_EVENT_MODE;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    ENTER("fmi3Terminate", STATE_EVENT_MODE | STATE_CONTINUOUS_TIME_MODE | STATE_STEP_MODE);
    Status status = terminate_events(INSTANCE);
    if (status != STATUS_OK) return (fmi3Status)status;
    INSTANCE->s.state = STATE_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    ENTER("fmi3Reset", ANY_STATE);
    instance_reset(INSTANCE);
    return fmi3OK;
}

static int value_count_matches(fmi3Instance instance, const char *function, size_t nValueReferences, size_t nValues) {
    if (nValueReferences == nValues) return 1;
    log_error(INSTANCE, "%s: nValues = %zu; expected nValueReferences = %zu (all variables are scalars)", function,
              nValues, nValueReferences);
    return 0;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues) {
    ENTER("fmi3GetFloat64", ANY_STATE); /* in the Error state too, for debugging (FMI 3.0, section 2.3.1) */
    if (!value_count_matches(instance, "fmi3GetFloat64", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)get_float64(INSTANCE, "fmi3GetFloat64", valueReferences, nValueReferences, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues) {
    ENTER("fmi3SetFloat64", ANY_STATE_BUT_FAILED & ~STATE_TERMINATED);
    if (!value_count_matches(instance, "fmi3SetFloat64", nValueReferences, nValues)) return fmi3Error;
    return (fmi3Status)set_float64(INSTANCE, "fmi3SetFloat64", valueReferences, nValueReferences, values);
}

/* Int32 and Boolean values are stored as doubles: converted one by one, checked by the core. */
#define DISCRETE_ACCESSORS(GET, SET, TYPE, VARIABLE_TYPE)                                                          \
    fmi3Status GET(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,    \
                   TYPE values[], size_t nValues) {                                                               \
        ENTER(#GET, ANY_STATE_BUT_FAILED);                                                                        \
        if (!value_count_matches(instance, #GET, nValueReferences, nValues)) return fmi3Error;                    \
        for (size_t i = 0; i < nValueReferences; i++) {                                                           \
            double stored;                                                                                        \
            fmi3Status status =                                                                                   \
                (fmi3Status)get_values(INSTANCE, #GET, VARIABLE_TYPE, &valueReferences[i], 1, &stored);           \
            if (status != fmi3OK) return status;                                                                  \
            values[i] = (TYPE)stored;                                                                             \
        }                                                                                                         \
        return fmi3OK;                                                                                            \
    }                                                                                                             \
    fmi3Status SET(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,    \
                   const TYPE values[], size_t nValues) {                                                         \
        ENTER(#SET, ANY_STATE_BUT_FAILED & ~STATE_TERMINATED);                                                    \
        if (!value_count_matches(instance, #SET, nValueReferences, nValues)) return fmi3Error;                    \
        if (discrete_input_in_continuous_time(INSTANCE, #SET, VARIABLE_TYPE, valueReferences, nValueReferences,  \
                                              "fmi3EnterEventMode"))                                        \
            return fmi3Error;                                                                                     \
        for (size_t i = 0; i < nValueReferences; i++) {                                                           \
            double stored = VARIABLE_TYPE == VARIABLE_BOOLEAN ? (values[i] != 0) : (double)values[i];             \
            fmi3Status status =                                                                                   \
                (fmi3Status)set_values(INSTANCE, #SET, VARIABLE_TYPE, &valueReferences[i], 1, &stored);           \
            if (status != fmi3OK) return status;                                                                  \
        }                                                                                                         \
        return fmi3OK;                                                                                            \
    }
DISCRETE_ACCESSORS(fmi3GetInt32, fmi3SetInt32, fmi3Int32, VARIABLE_INTEGER)
DISCRETE_ACCESSORS(fmi3GetBoolean, fmi3SetBoolean, fmi3Boolean, VARIABLE_BOOLEAN)

static fmi3Status no_variables_of_type(fmi3Instance instance, const char *function, const fmi3ValueReference vr[],
                                       size_t n) {
    if (n == 0) return fmi3OK;
    log_error(INSTANCE, "%s: valueReferences[0] = %u; this FMU has only Float64, Int32 and Boolean variables",
              function, vr[0]);
    return fmi3Error;
}

/* The model has only Float64, Int32 and Boolean variables: any other type's value reference is wrong. */
#define NO_VARIABLES_OF_TYPE(FUNCTION, TYPE, CONST)                                                              \
    fmi3Status FUNCTION(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                        CONST TYPE values[], size_t nValues) {                                                  \
        ENTER(#FUNCTION, ANY_STATE);                                                                            \
        (void)values, (void)nValues;                                                                            \
        return no_variables_of_type(instance, #FUNCTION, valueReferences, nValueReferences);                    \
    }
NO_VARIABLES_OF_TYPE(fmi3GetFloat32, fmi3Float32, )
NO_VARIABLES_OF_TYPE(fmi3GetInt8, fmi3Int8, )
NO_VARIABLES_OF_TYPE(fmi3GetUInt8, fmi3UInt8, )
NO_VARIABLES_OF_TYPE(fmi3GetInt16, fmi3Int16, )
NO_VARIABLES_OF_TYPE(fmi3GetUInt16, fmi3UInt16, )
NO_VARIABLES_OF_TYPE(fmi3GetUInt32, fmi3UInt32, )
NO_VARIABLES_OF_TYPE(fmi3GetInt64, fmi3Int64, )
NO_VARIABLES_OF_TYPE(fmi3GetUInt64, fmi3UInt64, )
NO_VARIABLES_OF_TYPE(fmi3GetString, fmi3String, )
NO_VARIABLES_OF_TYPE(fmi3SetFloat32, fmi3Float32, const)
NO_VARIABLES_OF_TYPE(fmi3SetInt8, fmi3Int8, const)
NO_VARIABLES_OF_TYPE(fmi3SetUInt8, fmi3UInt8, const)
NO_VARIABLES_OF_TYPE(fmi3SetInt16, fmi3Int16, const)
NO_VARIABLES_OF_TYPE(fmi3SetUInt16, fmi3UInt16, const)
NO_VARIABLES_OF_TYPE(fmi3SetUInt32, fmi3UInt32, const)
NO_VARIABLES_OF_TYPE(fmi3SetInt64, fmi3Int64, const)
NO_VARIABLES_OF_TYPE(fmi3SetUInt64, fmi3UInt64, const)
NO_VARIABLES_OF_TYPE(fmi3SetString, fmi3String, const)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    ENTER("fmi3GetBinary", ANY_STATE_BUT_FAILED);
    (void)valueSizes, (void)values, (void)nValues;
    return no_variables_of_type(instance, "fmi3GetBinary", valueReferences, nValueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    ENTER("fmi3SetBinary", ANY_STATE_BUT_FAILED);
    (void)valueSizes, (void)values, (void)nValues;
    return no_variables_of_type(instance, "fmi3SetBinary", valueReferences, nValueReferences);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[]) {
    ENTER("fmi3GetClock", ANY_STATE_BUT_FAILED);
    (void)values;
    return no_variables_of_type(instance, "fmi3GetClock", valueReferences, nValueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[]) {
    ENTER("fmi3SetClock", ANY_STATE_BUT_FAILED);
    (void)values;
    return no_variables_of_type(instance, "fmi3SetClock", valueReferences, nValueReferences);
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    ENTER("fmi3GetNumberOfVariableDependencies", ANY_STATE_BUT_FAILED);
    (void)valueReference, (void)nDependencies;
    log_error(INSTANCE, "fmi3GetNumberOfVariableDependencies: not supported; the dependencies are in the ModelStructure");
    return fmi3Error;
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    ENTER("fmi3GetVariableDependencies", ANY_STATE_BUT_FAILED);
    (void)dependent, (void)elementIndicesOfDependent, (void)independents;
    (void)elementIndicesOfIndependents, (void)dependencyKinds, (void)nDependencies;
    log_error(INSTANCE, "fmi3GetVariableDependencies: not supported; the dependencies are in the ModelStructure");
    return fmi3Error;
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    ENTER("fmi3GetFMUState", ANY_STATE_BUT_FAILED);
    return (fmi3Status)get_fmu_state(INSTANCE, "fmi3GetFMUState", FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    ENTER("fmi3SetFMUState", ANY_STATE_BUT_FAILED);
    return (fmi3Status)set_fmu_state(INSTANCE, "fmi3SetFMUState", FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    ENTER("fmi3FreeFMUState", ANY_STATE);
    free_fmu_state(INSTANCE, FMUState);
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    ENTER("fmi3SerializedFMUStateSize", ANY_STATE_BUT_FAILED);
    NOT_NULL("fmi3SerializedFMUStateSize", FMUState);
    return (fmi3Status)serialized_fmu_state_size(INSTANCE, "fmi3SerializedFMUStateSize", size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size) {
    ENTER("fmi3SerializeFMUState", ANY_STATE_BUT_FAILED);
    return (fmi3Status)serialize_fmu_state(INSTANCE, "fmi3SerializeFMUState", FMUState, (unsigned char *)serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size, fmi3FMUState *FMUState) {
    ENTER("fmi3DeserializeFMUState", ANY_STATE_BUT_FAILED);
    return (fmi3Status)deserialize_fmu_state(INSTANCE, "fmi3DeserializeFMUState", (const unsigned char *)serializedState, size, FMUState);
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    ENTER("fmi3GetDirectionalDerivative", STATE_INITIALIZATION_MODE | STATE_EVENT_MODE | STATE_CONTINUOUS_TIME_MODE |
                                              STATE_STEP_MODE | STATE_TERMINATED);
    if (nSeed != nKnowns || nSensitivity != nUnknowns) {
        log_error(INSTANCE, "fmi3GetDirectionalDerivative: nSeed = %zu, nSensitivity = %zu; expected %zu and %zu",
                  nSeed, nSensitivity, nKnowns, nUnknowns);
        return fmi3Error;
    }
    return (fmi3Status)directional_derivative(INSTANCE, "fmi3GetDirectionalDerivative", unknowns, nUnknowns, knowns,
                                              nKnowns, seed, sensitivity);
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    ENTER("fmi3GetAdjointDerivative", STATE_INITIALIZATION_MODE | STATE_EVENT_MODE | STATE_CONTINUOUS_TIME_MODE |
                                          STATE_STEP_MODE | STATE_TERMINATED);
    if (nSeed != nUnknowns || nSensitivity != nKnowns) {
        log_error(INSTANCE, "fmi3GetAdjointDerivative: nSeed = %zu, nSensitivity = %zu; expected %zu and %zu",
                  nSeed, nSensitivity, nUnknowns, nKnowns);
        return fmi3Error;
    }
    return (fmi3Status)adjoint_derivative(INSTANCE, "fmi3GetAdjointDerivative", unknowns, nUnknowns, knowns, nKnowns,
                                          seed, sensitivity);
}

#define CLOCK_FUNCTION(FUNCTION, ...)                                   \
    fmi3Status FUNCTION(fmi3Instance instance, __VA_ARGS__) {          \
        ENTER(#FUNCTION, ANY_STATE_BUT_FAILED);                         \
        return not_supported(instance, #FUNCTION);                      \
    }
CLOCK_FUNCTION(fmi3GetIntervalDecimal, const fmi3ValueReference vr[], size_t n, fmi3Float64 intervals[],
               fmi3IntervalQualifier qualifiers[])
CLOCK_FUNCTION(fmi3GetIntervalFraction, const fmi3ValueReference vr[], size_t n, fmi3UInt64 counters[],
               fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
CLOCK_FUNCTION(fmi3GetShiftDecimal, const fmi3ValueReference vr[], size_t n, fmi3Float64 shifts[])
CLOCK_FUNCTION(fmi3GetShiftFraction, const fmi3ValueReference vr[], size_t n, fmi3UInt64 counters[],
               fmi3UInt64 resolutions[])
CLOCK_FUNCTION(fmi3SetIntervalDecimal, const fmi3ValueReference vr[], size_t n, const fmi3Float64 intervals[])
CLOCK_FUNCTION(fmi3SetIntervalFraction, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 counters[],
               const fmi3UInt64 resolutions[])
CLOCK_FUNCTION(fmi3SetShiftDecimal, const fmi3ValueReference vr[], size_t n, const fmi3Float64 shifts[])
CLOCK_FUNCTION(fmi3SetShiftFraction, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 counters[],
               const fmi3UInt64 resolutions[])
CLOCK_FUNCTION(fmi3ActivateModelPartition, fmi3ValueReference clockReference, fmi3Float64 activationTime)

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    ENTER("fmi3EnterConfigurationMode", ANY_STATE_BUT_FAILED);
    return not_supported(instance, "fmi3EnterConfigurationMode");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    ENTER("fmi3ExitConfigurationMode", ANY_STATE_BUT_FAILED);
    return not_supported(instance, "fmi3ExitConfigurationMode");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    ENTER("fmi3EvaluateDiscreteStates", STATE_EVENT_MODE | STATE_STEP_MODE);
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    ENTER("fmi3UpdateDiscreteStates", STATE_EVENT_MODE);
    int states_changed, next_time_defined;
    double next_time;
    /* the whole event iteration in one call: no further call is needed */
    Status status = update_discrete_states(INSTANCE, &states_changed, &next_time_defined, &next_time);
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = states_changed ? fmi3True : fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = next_time_defined ? fmi3True : fmi3False;
    if (nextEventTime) *nextEventTime = next_time;
    return (fmi3Status)status;
}

/* ---- Model Exchange ---- */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    ENTER("fmi3EnterContinuousTimeMode", STATE_EVENT_MODE);
    MODEL_EXCHANGE_ONLY("fmi3EnterContinuousTimeMode");
    INSTANCE->s.state = STATE_CONTINUOUS_TIME_MODE;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    ENTER("fmi3CompletedIntegratorStep", STATE_CONTINUOUS_TIME_MODE);
    (void)noSetFMUStatePriorToCurrentPoint;
    NOT_NULL("fmi3CompletedIntegratorStep", enterEventMode);
    NOT_NULL("fmi3CompletedIntegratorStep", terminateSimulation);
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    ENTER("fmi3SetTime", STATE_EVENT_MODE | STATE_CONTINUOUS_TIME_MODE);
    MODEL_EXCHANGE_ONLY("fmi3SetTime");
    return (fmi3Status)set_time(INSTANCE, time);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    ENTER("fmi3SetContinuousStates", STATE_CONTINUOUS_TIME_MODE);
    return (fmi3Status)set_continuous_states(INSTANCE, "fmi3SetContinuousStates", continuousStates, nContinuousStates);
}

#define ME_EVALUATION_STATES (STATE_INITIALIZATION_MODE | STATE_EVENT_MODE | STATE_CONTINUOUS_TIME_MODE | STATE_TERMINATED)

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates) {
    ENTER("fmi3GetContinuousStateDerivatives", ME_EVALUATION_STATES);
    return (fmi3Status)get_derivatives(INSTANCE, "fmi3GetContinuousStateDerivatives", derivatives, nContinuousStates);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    ENTER("fmi3GetEventIndicators", ME_EVALUATION_STATES);
    return (fmi3Status)get_event_indicators(INSTANCE, "fmi3GetEventIndicators", eventIndicators, nEventIndicators);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    ENTER("fmi3GetContinuousStates", ME_EVALUATION_STATES | STATE_FAILED);
    return (fmi3Status)get_continuous_states(INSTANCE, "fmi3GetContinuousStates", continuousStates, nContinuousStates);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates) {
    ENTER("fmi3GetNominalsOfContinuousStates", ANY_STATE_BUT_FAILED);
    return (fmi3Status)get_nominals(INSTANCE, "fmi3GetNominalsOfContinuousStates", nominals, nContinuousStates);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    ENTER("fmi3GetNumberOfEventIndicators", ANY_STATE_BUT_FAILED);
    NOT_NULL("fmi3GetNumberOfEventIndicators", nEventIndicators);
    *nEventIndicators = N_EVENT_INDICATORS;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    ENTER("fmi3GetNumberOfContinuousStates", ANY_STATE_BUT_FAILED);
    NOT_NULL("fmi3GetNumberOfContinuousStates", nContinuousStates);
    *nContinuousStates = N_STATES;
    return fmi3OK;
}

/* ---- Co-Simulation ---- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    /* Step Mode is entered from Event Mode, which only a Co-Simulation instance with eventModeUsed has
     * (refused at instantiation); without it, fmi3ExitInitializationMode enters Step Mode itself. */
    ENTER("fmi3EnterStepMode", STATE_EVENT_MODE);
    if (INSTANCE->interface_type != INTERFACE_CO_SIMULATION) {
        log_error(INSTANCE, "fmi3EnterStepMode: Illegal call sequence: only for Co-Simulation instances");
        return fmi3Error;
    }
    INSTANCE->s.state = STATE_STEP_MODE;
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    ENTER("fmi3GetOutputDerivatives", STATE_STEP_MODE | STATE_TERMINATED);
    (void)valueReferences, (void)nValueReferences, (void)orders, (void)values, (void)nValues;
    return not_supported(instance, "fmi3GetOutputDerivatives");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    fmi3Status status;
    ENTER("fmi3DoStep", STATE_STEP_MODE);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (INSTANCE->interface_type != INTERFACE_CO_SIMULATION) {
        log_error(INSTANCE, "fmi3DoStep: Illegal call sequence: only for Co-Simulation instances");
        return fmi3Error;
    }
    status = (fmi3Status)do_step(INSTANCE, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = INSTANCE->assertion_failed ? fmi3True : fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = INSTANCE->s.values[VR_TIME];
    return status;
}
