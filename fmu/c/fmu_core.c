/* Generic FMU core; see fmu_core.h. */
#include "fmu_core.h"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_STEPS_PER_COMMUNICATION_STEP 1000000
#define MAX_EVENT_ITERATIONS 100
#define MAX_MESSAGE 1024

static const char *state_name(ModelState state) {
    switch (state) {
    case STATE_INSTANTIATED: return "Instantiated";
    case STATE_INITIALIZATION_MODE: return "InitializationMode";
    case STATE_EVENT_MODE: return "EventMode";
    case STATE_CONTINUOUS_TIME_MODE: return "ContinuousTimeMode";
    case STATE_STEP_MODE: return "StepMode";
    case STATE_TERMINATED: return "Terminated";
    default: return "Error";
    }
}

static void log_message(Instance *instance, Status status, const char *category, const char *format, va_list args) {
    char message[MAX_MESSAGE];
    if (!instance->log) return;
    vsnprintf(message, sizeof message, format, args);
    instance->log(instance->log_environment, status, category, message);
}

void log_error(Instance *instance, const char *format, ...) {
    va_list args;
    va_start(args, format);
    log_message(instance, STATUS_ERROR, "logStatusError", format, args);
    va_end(args);
}

void log_info(Instance *instance, const char *format, ...) {
    va_list args;
    if (!instance->logging_on) return;
    va_start(args, format);
    log_message(instance, STATUS_OK, "logEvents", format, args);
    va_end(args);
}

int illegal_call(Instance *instance, const char *function, int allowed) {
    if (instance->s.state & allowed) return 0;
    log_error(instance, "%s: Illegal call sequence: not allowed in state %s", function, state_name(instance->s.state));
    return 1;
}

Instance *instance_new(const char *name, InterfaceType type, LogMessage log, void *environment, int logging_on,
                       const Memory *memory) {
    Memory allocator = {calloc, free};
    Instance *instance;
    if (memory && memory->allocate && memory->release) allocator = *memory;
    instance = allocator.allocate(1, sizeof *instance);
    if (!instance) return NULL;
    instance->memory = allocator;
    instance->instance_name = allocator.allocate(strlen(name) + 1, 1);
    if (!instance->instance_name) {
        allocator.release(instance);
        return NULL;
    }
    strcpy(instance->instance_name, name);
    instance->interface_type = type;
    instance->log = log;
    instance->log_environment = environment;
    instance->logging_on = logging_on;
    instance_reset(instance);
    return instance;
}

void instance_free(Instance *instance) {
    void (*release)(void *);
    if (!instance) return;
    release = instance->memory.release;
    release(instance->instance_name);
    release(instance);
}

void instance_reset(Instance *instance) {
    memcpy(instance->s.values, MODEL_START_VALUES, sizeof instance->s.values);
    memcpy(instance->s.start_states, MODEL_START_VALUES + FIRST_STATE, sizeof(double) * N_STATES);
    instance->s.step_size_hint = 0.0;
    instance->s.outputs_valid = 0;
    instance->s.state = STATE_INSTANTIATED;
    instance->s.tolerance = DEFAULT_TOLERANCE;
    instance->s.stop_time = 0.0;
    instance->s.stop_time_defined = 0;
    instance->assertion_failed = 0;
}

static Status fail(Instance *instance, Status status) {
    if (status >= STATUS_ERROR) instance->s.state = STATE_FAILED;
    return status;
}

static int all_finite(const double *values, size_t n) {
    for (size_t i = 0; i < n; i++)
        if (!isfinite(values[i])) return 0;
    return 1;
}

/* An assertion that fails rejects the step: logged with its message, Discard to the caller. */
static int assertions_hold(Instance *instance, double time, const double x[]) {
    const double *values = instance->s.values;
    int code = model_check(time, x, values + FIRST_INPUT, values + FIRST_PARAMETER);
    if (code == 0) return 1;
    if (code == 1) log_error(instance, "evaluation of the assertions failed at time %.17g", time);
    else log_error(instance, "assertion failed at time %.17g: %s", time, MODEL_CHECK_MESSAGES[code - 2]);
    return 0;
}

/* The states at the start from the start values set, the parameters and the inputs: start
 * expressions evaluated, initial equations solved by Newton (from the start values set). */
static Status initialise_states(Instance *instance) {
    double residual_norm;
    int code;
    memcpy(instance->s.values + FIRST_STATE, instance->s.start_states, sizeof(double) * N_STATES);
    code = model_initialise(instance->s.values, &residual_norm);
    if (code == 1) {
        log_error(instance, "initialisation: evaluation of the initial equations failed");
        return fail(instance, STATUS_ERROR);
    }
    if (code >= 2) {
        log_error(instance, "initialisation: Newton did not converge; residual %g of %s", residual_norm,
                  MODEL_INITIAL_EQUATIONS[code - 2]);
        return fail(instance, STATUS_ERROR);
    }
    return STATUS_OK;
}

/* Derivatives, algebraics and calculated parameters from the current values. */
static Status evaluate_outputs(Instance *instance) {
    int code = model_evaluate(instance->s.values);
    if (code >= 2) {
        log_error(instance, "nonlinear algebraic loop not solved at time %.17g: Newton missed %s",
                  instance->s.values[VR_TIME], MODEL_LOOP_EQUATIONS[code - 2]);
        return STATUS_DISCARD;
    }
    if (code != 0) {
        log_error(instance, "model evaluation failed at time %.17g", instance->s.values[VR_TIME]);
        return fail(instance, STATUS_ERROR);
    }
    if (!all_finite(instance->s.values + FIRST_DERIVATIVE, N_STATES) ||
        !all_finite(instance->s.values + FIRST_ALGEBRAIC, N_ALGEBRAICS)) {
        log_error(instance, "model evaluation gave NaN or infinity at time %.17g", instance->s.values[VR_TIME]);
        return fail(instance, STATUS_ERROR);
    }
    if (!assertions_hold(instance, instance->s.values[VR_TIME], instance->s.values + FIRST_STATE))
        return STATUS_DISCARD;
    instance->s.outputs_valid = 1;
    return STATUS_OK;
}

/* Computed values on demand, after any change of time, states, inputs or parameters; in
 * Initialization Mode the initial unknowns too (FMI 2.0 3.2.3, FMI 3.0 3.2.2): the states
 * from the initialisation for the values set so far. */
static Status update_outputs(Instance *instance) {
    if (instance->s.outputs_valid) return STATUS_OK;
    if (instance->s.state == STATE_INITIALIZATION_MODE) {
        Status status = initialise_states(instance);
        if (status != STATUS_OK) return status;
    }
    return evaluate_outputs(instance);
}

static int out_of_range(Instance *instance, const char *function, const unsigned int vr[], size_t n) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_VARIABLES) {
            log_error(instance, "%s: vr[%zu] = %u is not a value reference of this FMU (expected 0..%d)", function, i,
                      vr[i], N_VARIABLES - 1);
            return 1;
        }
    }
    return 0;
}

static const char *type_name(VariableType type) {
    return type == VARIABLE_INTEGER ? "Integer" : type == VARIABLE_BOOLEAN ? "Boolean" : "Real";
}

/* Returns 1 and logs when a value reference is not a variable of the accessor's type. */
static int wrong_type(Instance *instance, const char *function, VariableType type, const unsigned int vr[], size_t n) {
    for (size_t i = 0; i < n; i++) {
        if (MODEL_VARIABLE_ATTRIBUTES[vr[i]].type != type) {
            log_error(instance, "%s: variable %s (vr %u) is of type %s, not %s", function, MODEL_VARIABLE_NAMES[vr[i]],
                      vr[i], type_name(MODEL_VARIABLE_ATTRIBUTES[vr[i]].type), type_name(type));
            return 1;
        }
    }
    return 0;
}

Status get_float64(Instance *instance, const char *function, const unsigned int vr[], size_t n, double value[]) {
    return get_values(instance, function, VARIABLE_REAL, vr, n, value);
}

Status get_values(Instance *instance, const char *function, VariableType type, const unsigned int vr[], size_t n,
                  double value[]) {
    Status status;
    if (n > 0 && (!vr || !value)) {
        log_error(instance, "%s: vr and value must not be NULL when nvr = %zu", function, n);
        return fail(instance, STATUS_ERROR);
    }
    if (out_of_range(instance, function, vr, n) || wrong_type(instance, function, type, vr, n))
        return fail(instance, STATUS_ERROR);
    if (instance->s.state == STATE_FAILED) {
        /* FMI allows getters after an error, for debugging: the values at the failure, the
         * calculated ones evaluated when the model still evaluates (they may be NaN) */
        if (!instance->s.outputs_valid) (void)model_evaluate(instance->s.values);
    } else if (instance->s.state != STATE_INSTANTIATED) {
        /* In Instantiated mode, calculated values are not defined yet: report the start values. */
        status = update_outputs(instance);
        if (status != STATUS_OK) return status;
    }
    for (size_t i = 0; i < n; i++) value[i] = instance->s.values[vr[i]];
    return STATUS_OK;
}

static int settable(const Instance *instance, unsigned int vr) {
    const int before_simulation = STATE_INSTANTIATED | STATE_INITIALIZATION_MODE;
    if (MODEL_VARIABLE_ATTRIBUTES[vr].final) return 0;
    if (vr >= FIRST_PARAMETER && vr < FIRST_PARAMETER + N_PARAMETERS) return instance->s.state & before_simulation;
    if (vr >= FIRST_STATE && vr < FIRST_STATE + N_STATES) return instance->s.state & before_simulation;
    if (vr >= FIRST_DISCRETE && vr < FIRST_DISCRETE + N_DISCRETE) return instance->s.state & before_simulation;
    if (vr >= FIRST_INPUT && vr < FIRST_INPUT + N_INPUTS) return instance->s.state & ANY_STATE_BUT_FAILED & ~STATE_TERMINATED;
    return 0;
}

Status set_float64(Instance *instance, const char *function, const unsigned int vr[], size_t n, const double value[]) {
    return set_values(instance, function, VARIABLE_REAL, vr, n, value);
}

int discrete_input_in_continuous_time(Instance *instance, const char *function, VariableType type,
                                      const unsigned int vr[], size_t n, const char *how_to_event_mode) {
    if (instance->s.state != STATE_CONTINUOUS_TIME_MODE || !vr) return 0; /* NULL: refused by set_values */
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= FIRST_INPUT && vr[i] < FIRST_INPUT + N_INPUTS && MODEL_VARIABLE_ATTRIBUTES[vr[i]].type == type) {
            log_error(instance, "%s: variable %s (vr %u) is a discrete input; it cannot be set in Continuous-Time "
                      "Mode, only in Event Mode (%s first)", function, MODEL_VARIABLE_NAMES[vr[i]], vr[i],
                      how_to_event_mode);
            return 1;
        }
    }
    return 0;
}

Status set_values(Instance *instance, const char *function, VariableType type, const unsigned int vr[], size_t n,
                  const double value[]) {
    if (n > 0 && (!vr || !value)) {
        log_error(instance, "%s: vr and value must not be NULL when nvr = %zu", function, n);
        return fail(instance, STATUS_ERROR);
    }
    if (out_of_range(instance, function, vr, n) || wrong_type(instance, function, type, vr, n))
        return fail(instance, STATUS_ERROR);
    for (size_t i = 0; i < n; i++) {
        const VariableAttributes *attributes = &MODEL_VARIABLE_ATTRIBUTES[vr[i]];
        if (attributes->final) {
            log_error(instance, "%s: variable %s (vr %u) is a final parameter; it cannot be set", function,
                      MODEL_VARIABLE_NAMES[vr[i]], vr[i]);
            return fail(instance, STATUS_ERROR);
        }
        if (!settable(instance, vr[i])) {
            log_error(instance, "%s: variable %s (vr %u) cannot be set in state %s", function,
                      MODEL_VARIABLE_NAMES[vr[i]], vr[i], state_name(instance->s.state));
            return fail(instance, STATUS_ERROR);
        }
        if (!isfinite(value[i])) {
            log_error(instance, "%s: value[%zu] for %s (vr %u) is %g; expected a finite number", function, i,
                      MODEL_VARIABLE_NAMES[vr[i]], vr[i], value[i]);
            return fail(instance, STATUS_ERROR);
        }
        if (value[i] < attributes->min || value[i] > attributes->max) {
            log_error(instance, "%s: %s = %.17g is outside its range [%.17g, %.17g]", function,
                      MODEL_VARIABLE_NAMES[vr[i]], value[i], attributes->min, attributes->max);
            return fail(instance, STATUS_ERROR);
        }
    }
    for (size_t i = 0; i < n; i++) {
        instance->s.values[vr[i]] = value[i];
        if (vr[i] >= FIRST_STATE && vr[i] < FIRST_STATE + N_STATES) /* settable before the start only */
            instance->s.start_states[vr[i] - FIRST_STATE] = value[i];
    }
    instance->s.outputs_valid = 0;
    return STATUS_OK;
}

Status enter_initialization(Instance *instance, double tolerance, int tolerance_defined, double start_time,
                            double stop_time, int stop_time_defined) {
    if (tolerance_defined) {
        if (!(tolerance > 0.0) || !isfinite(tolerance)) {
            log_error(instance, "tolerance = %g; expected a positive number", tolerance);
            return fail(instance, STATUS_ERROR);
        }
        instance->s.tolerance = tolerance;
    }
    if (stop_time_defined && stop_time < start_time) {
        log_error(instance, "stopTime = %.17g is before startTime = %.17g", stop_time, start_time);
        return fail(instance, STATUS_ERROR);
    }
    instance->s.values[VR_TIME] = start_time;
    instance->s.stop_time = stop_time;
    instance->s.stop_time_defined = stop_time_defined;
    instance->s.state = STATE_INITIALIZATION_MODE;
    instance->s.outputs_valid = 0;
    return STATUS_OK;
}

Status exit_initialization(Instance *instance) {
    int states_changed;
    Status status = initialise_states(instance);
    if (status != STATUS_OK) return status;
    instance->s.outputs_valid = 0;
    /* the initial event: conditions true at the start do not fire, initial() and due samples do */
    if (model_event_reset(instance->s.values) != 0) {
        log_error(instance, "initial event update failed at time %.17g", instance->s.values[VR_TIME]);
        return fail(instance, STATUS_ERROR);
    }
    status = event_iteration(instance, 1, 0, &states_changed);
    if (status != STATUS_OK) return status;
    status = evaluate_outputs(instance); /* at the states after the initial event, not initialised again */
    if (status != STATUS_OK) return status;
    instance->s.state = instance->interface_type == INTERFACE_CO_SIMULATION ? STATE_STEP_MODE : STATE_EVENT_MODE;
    return STATUS_OK;
}

/* ---- directional derivatives from the exact Jacobians ---- */

/* Row of an unknown in model_jacobian's d[xdot; z]/d[x; u], or -1 when it has none. */
static int jacobian_row(unsigned int vr) {
    if (vr >= FIRST_DERIVATIVE && vr < FIRST_DERIVATIVE + N_STATES) return (int)(vr - FIRST_DERIVATIVE);
    if (vr >= FIRST_ALGEBRAIC && vr < FIRST_ALGEBRAIC + N_ALGEBRAICS) return N_STATES + (int)(vr - FIRST_ALGEBRAIC);
    return -1;
}

static int jacobian_column(unsigned int vr) {
    if (vr >= FIRST_STATE && vr < FIRST_STATE + N_STATES) return (int)(vr - FIRST_STATE);
    if (vr >= FIRST_INPUT && vr < FIRST_INPUT + N_INPUTS) return N_STATES + (int)(vr - FIRST_INPUT);
    return -1;
}

static int is_state(unsigned int vr) { return vr >= FIRST_STATE && vr < FIRST_STATE + N_STATES; }

static int is_tunable_parameter(unsigned int vr) {
    return vr >= FIRST_PARAMETER && vr < FIRST_PARAMETER + N_PARAMETERS && !MODEL_VARIABLE_ATTRIBUTES[vr].final;
}

/* Row of an unknown in model_initial_jacobian's d[pc; x0; xdot; z]/d[x; u; p], or -1 (a final
 * parameter bound to a literal: it depends on nothing). */
static int initial_row(unsigned int vr) {
    if (vr >= FIRST_CALCULATED_PARAMETER && vr < FIRST_CALCULATED_PARAMETER + N_CALCULATED_PARAMETERS)
        return (int)(vr - FIRST_CALCULATED_PARAMETER);
    if (is_state(vr)) return N_CALCULATED_PARAMETERS + (int)(vr - FIRST_STATE);
    if (jacobian_row(vr) >= 0) return N_CALCULATED_PARAMETERS + N_STATES + jacobian_row(vr);
    return -1;
}

/* Column of a known of Initialization Mode (a state, an input or, else, a tunable parameter). */
static int initial_column(unsigned int vr) {
    if (jacobian_column(vr) >= 0) return jacobian_column(vr);
    return N_STATES + N_INPUTS + (int)(vr - FIRST_PARAMETER);
}

#define INITIAL_ROWS (N_CALCULATED_PARAMETERS + 2 * N_STATES + N_ALGEBRAICS)
#define PARTIALS_SIZE (JACOBIAN_SIZE > INITIAL_JACOBIAN_SIZE ? JACOBIAN_SIZE : INITIAL_JACOBIAN_SIZE)

/* d unknown/d known from the Jacobian that evaluate_partials filled for the instance's mode. */
static double partial(const Instance *instance, const double jacobian[], unsigned int unknown, unsigned int known) {
    if (instance->s.state == STATE_INITIALIZATION_MODE) {
        int row = initial_row(unknown);
        return row < 0 ? 0.0 : jacobian[initial_column(known) * INITIAL_ROWS + row];
    }
    if (is_state(unknown)) return unknown == known ? 1.0 : 0.0; /* the states are knowns themselves */
    if (jacobian_row(unknown) < 0) return 0.0; /* a calculated parameter: constant after initialisation */
    return jacobian[jacobian_column(known) * (N_STATES + N_ALGEBRAICS) + jacobian_row(unknown)];
}

/* Checks a derivative request and evaluates the Jacobian its partials come from. A request the
 * FMU cannot answer is refused without changing the instance's state: nothing was computed, and
 * the instance stays usable. Only a failing evaluation puts it into the Error state. */
static Status evaluate_partials(Instance *instance, const char *function, const unsigned int unknowns[],
                                size_t n_unknowns, const unsigned int knowns[], size_t n_knowns,
                                const double seed[], size_t n_seed, const double sensitivity[],
                                size_t n_sensitivity, double jacobian[]) {
    int initialization = instance->s.state == STATE_INITIALIZATION_MODE;
    Status status;
    if ((n_unknowns > 0 && !unknowns) || (n_knowns > 0 && !knowns) || (n_seed > 0 && !seed) ||
        (n_sensitivity > 0 && !sensitivity)) {
        log_error(instance, "%s: unknowns, knowns, seed and sensitivity must not be NULL (nUnknown = %zu, nKnown = %zu)",
                  function, n_unknowns, n_knowns);
        return STATUS_ERROR;
    }
    if (out_of_range(instance, function, unknowns, n_unknowns) || out_of_range(instance, function, knowns, n_knowns))
        return STATUS_ERROR;
    for (size_t j = 0; j < n_knowns; j++) {
        if (jacobian_column(knowns[j]) >= 0 || (initialization && is_tunable_parameter(knowns[j]))) continue;
        log_error(instance, "%s: known %s (vr %u) is not a state or an input%s", function,
                  MODEL_VARIABLE_NAMES[knowns[j]], knowns[j],
                  is_tunable_parameter(knowns[j]) ? " (parameters are knowns only in Initialization Mode)"
                                                  : " or a tunable parameter");
        return STATUS_ERROR;
    }
    for (size_t i = 0; i < n_unknowns; i++) {
        if (jacobian_row(unknowns[i]) < 0 && !is_state(unknowns[i]) && !MODEL_VARIABLE_ATTRIBUTES[unknowns[i]].final) {
            log_error(instance, "%s: unknown %s (vr %u) is not a derivative, output, state or calculated parameter",
                      function, MODEL_VARIABLE_NAMES[unknowns[i]], unknowns[i]);
            return STATUS_ERROR;
        }
    }
    if (initialization) { /* at the initial unknowns of the values set so far */
        status = update_outputs(instance);
        if (status != STATUS_OK) return status;
    }
    if ((initialization ? model_initial_jacobian : model_jacobian)(instance->s.values, jacobian) != 0) {
        log_error(instance, "%s: Jacobian evaluation failed at time %.17g", function, instance->s.values[VR_TIME]);
        return fail(instance, STATUS_ERROR);
    }
    return STATUS_OK;
}

Status directional_derivative(Instance *instance, const char *function, const unsigned int unknowns[],
                              size_t n_unknowns, const unsigned int knowns[], size_t n_knowns,
                              const double seed[], double sensitivity[]) {
    double jacobian[PARTIALS_SIZE];
    Status status = evaluate_partials(instance, function, unknowns, n_unknowns, knowns, n_knowns, seed, n_knowns,
                                      sensitivity, n_unknowns, jacobian);
    if (status != STATUS_OK) return status;
    for (size_t i = 0; i < n_unknowns; i++) {
        double sum = 0.0;
        for (size_t j = 0; j < n_knowns; j++) sum += partial(instance, jacobian, unknowns[i], knowns[j]) * seed[j];
        sensitivity[i] = sum;
    }
    return STATUS_OK;
}

Status adjoint_derivative(Instance *instance, const char *function, const unsigned int unknowns[],
                          size_t n_unknowns, const unsigned int knowns[], size_t n_knowns,
                          const double seed[], double sensitivity[]) {
    double jacobian[PARTIALS_SIZE];
    Status status = evaluate_partials(instance, function, unknowns, n_unknowns, knowns, n_knowns, seed, n_unknowns,
                                      sensitivity, n_knowns, jacobian);
    if (status != STATUS_OK) return status;
    for (size_t j = 0; j < n_knowns; j++) {
        double sum = 0.0;
        for (size_t i = 0; i < n_unknowns; i++) sum += seed[i] * partial(instance, jacobian, unknowns[i], knowns[j]);
        sensitivity[j] = sum;
    }
    return STATUS_OK;
}

/* ---- Co-Simulation: Dormand-Prince 5(4) with error control ---- */

static const double RK_C[RK_STAGES] = {0.0, 1.0 / 5, 3.0 / 10, 4.0 / 5, 8.0 / 9, 1.0, 1.0};
static const double RK_A[RK_STAGES][RK_STAGES - 1] = {
    {0},
    {1.0 / 5},
    {3.0 / 40, 9.0 / 40},
    {44.0 / 45, -56.0 / 15, 32.0 / 9},
    {19372.0 / 6561, -25360.0 / 2187, 64448.0 / 6561, -212.0 / 729},
    {9017.0 / 3168, -355.0 / 33, 46732.0 / 5247, 49.0 / 176, -5103.0 / 18656},
    {35.0 / 384, 0.0, 500.0 / 1113, 125.0 / 192, -2187.0 / 6784, 11.0 / 84}};
/* Difference between the fifth- and fourth-order weights: the local error estimate. */
static const double RK_E[RK_STAGES] = {71.0 / 57600, 0.0, -71.0 / 16695, 71.0 / 1920, -17253.0 / 339200, 22.0 / 525,
                                       -1.0 / 40};

static int rhs(Instance *instance, double time, const double x[], double xdot[]) {
    const double *values = instance->s.values;
    int code = model_derivatives(time, x, values + FIRST_INPUT, values + FIRST_PARAMETER, xdot);
    if (code >= 2) {
        log_error(instance, "nonlinear algebraic loop not solved at time %.17g: Newton missed %s", time,
                  MODEL_LOOP_EQUATIONS[code - 2]);
        instance->step_rejected = 1;
        return 0;
    }
    if (code != 0) return 0;
    return all_finite(xdot, N_STATES);
}

static double error_norm(const double x[], const double x_new[], const double error[], double tolerance) {
    double sum = 0.0;
    for (int i = 0; i < N_STATES; i++) {
        double scale = tolerance * (1.0 + fmax(fabs(x[i]), fabs(x_new[i])));
        sum += (error[i] / scale) * (error[i] / scale);
    }
    return N_STATES ? sqrt(sum / N_STATES) : 0.0;
}

/* Hairer, Norsett & Wanner's starting step: the step whose first-order term is 1 % of the state. */
static double initial_step(const double x[], const double xdot[], double tolerance) {
    double d0 = 0.0, d1 = 0.0;
    for (int i = 0; i < N_STATES; i++) {
        double scale = tolerance * (1.0 + fabs(x[i]));
        d0 += (x[i] / scale) * (x[i] / scale);
        d1 += (xdot[i] / scale) * (xdot[i] / scale);
    }
    if (d0 < 1e-10 || d1 < 1e-10) return 1e-6;
    return 0.01 * sqrt(d0 / d1);
}

/* One Dormand-Prince step of size step from (time, x), k[0] = f(time, x): the fifth-order
 * solution into x_new, the error estimate into error; 0 when the derivatives diverged. */
static int rk_step(Instance *instance, double time, const double x[], double step, double x_new[], double error[]) {
    double (*k)[N_STATES_ALLOC] = instance->stages;
    for (int s = 1; s < RK_STAGES; s++) {
        for (int i = 0; i < N_STATES; i++) {
            double increment = 0.0;
            for (int j = 0; j < s; j++) increment += RK_A[s][j] * k[j][i];
            x_new[i] = x[i] + step * increment;
        }
        if (!rhs(instance, time + RK_C[s] * step, x_new, k[s])) return 0;
    }
    /* the seventh stage is evaluated at the fifth-order solution: x_new holds it */
    for (int i = 0; i < N_STATES; i++) {
        double e = 0.0;
        for (int s = 0; s < RK_STAGES; s++) e += RK_E[s] * k[s][i];
        error[i] = step * e;
    }
    return 1;
}

static int indicators_at(Instance *instance, double time, const double x[], double z[]) {
    const double *values = instance->s.values;
    return model_event_indicators(time, x, values + FIRST_INPUT, values + FIRST_PARAMETER, z) == 0;
}

/* A zero crossing between two evaluations of the indicators, as Model Exchange integrators see it. */
static int crossed(const double before[], const double after[]) {
    for (int i = 0; i < N_EVENT_INDICATORS; i++)
        if ((before[i] < 0.0 && after[i] >= 0.0) || (before[i] > 0.0 && after[i] <= 0.0)) return 1;
    return 0;
}

/* The earliest crossing within the accepted step (time, x) -> time + step, by bisection on
 * single steps from time; the event is placed just past it (where the indicator has changed
 * sign), within 1e-13 relative. Returns the step to it, x_event the state there; -1 if the
 * derivatives diverged. */
static double locate_crossing(Instance *instance, double time, const double x[], const double z[], double step,
                              double x_event[]) {
    double lo = 0.0, hi = step, x_trial[N_STATES_ALLOC], error[N_STATES_ALLOC], z_trial[N_EVENT_INDICATORS_ALLOC];
    while (hi - lo > 1e-13 * fmax(1.0, fabs(time))) {
        double mid = 0.5 * (lo + hi);
        if (!rk_step(instance, time, x, mid, x_trial, error) || !indicators_at(instance, time + mid, x_trial, z_trial))
            return -1.0;
        if (crossed(z, z_trial)) {
            hi = mid;
            memcpy(x_event, x_trial, sizeof(double) * N_STATES);
        } else {
            lo = mid;
        }
    }
    if (hi == step && !rk_step(instance, time, x, hi, x_event, error)) return -1.0;
    return hi;
}

Status do_step(Instance *instance, double current_time, double step_size) {
    double *values = instance->s.values;
    double (*k)[N_STATES_ALLOC] = instance->stages;
    double x[N_STATES_ALLOC], x_new[N_STATES_ALLOC], error[N_STATES_ALLOC];
    double z[N_EVENT_INDICATORS_ALLOC], z_new[N_EVENT_INDICATORS_ALLOC];
    double time = values[VR_TIME];
    double target = current_time + step_size;
    double next_event = model_next_event_time(values);
    double h;
    long steps = 0;

    instance->assertion_failed = 0;
    if (!(step_size > 0.0) || !isfinite(step_size)) {
        log_error(instance, "doStep: communicationStepSize = %g; expected a positive number", step_size);
        return fail(instance, STATUS_ERROR);
    }
    if (fabs(current_time - time) > 1e-9 * fmax(1.0, fabs(time))) {
        log_error(instance, "doStep: currentCommunicationPoint = %.17g; expected the FMU's time %.17g", current_time, time);
        return fail(instance, STATUS_ERROR);
    }
    if (instance->s.stop_time_defined && target > instance->s.stop_time * (1 + 1e-12) + 1e-12) {
        log_error(instance, "doStep: step to %.17g goes past stopTime = %.17g", target, instance->s.stop_time);
        return fail(instance, STATUS_ERROR);
    }
    memcpy(x, values + FIRST_STATE, sizeof(double) * N_STATES);
    if (!rhs(instance, time, x, k[0])) goto diverged;
    if (!indicators_at(instance, time, x, z)) goto diverged;
    h = instance->s.step_size_hint > 0.0 ? instance->s.step_size_hint : initial_step(x, k[0], instance->s.tolerance);

    while (time < target) {
        int last = 0, time_event = 0;
        double end = target, step = h;
        if (next_event > time && next_event <= target) { /* a sample instant: step onto it */
            end = next_event;
            time_event = 1;
        }
        if (time + 1.01 * step >= end) { /* land on the end, no sliver step */
            step = end - time;
            last = 1;
        }
        if (!rk_step(instance, time, x, step, x_new, error)) goto diverged;
        double norm = error_norm(x, x_new, error, instance->s.tolerance);
        double factor = norm > 0.0 ? 0.9 * pow(norm, -0.2) : 5.0;
        factor = fmin(5.0, fmax(0.2, factor));
        if (norm <= 1.0) {
            double reached = last ? end : time + step;
            int event = time_event && last;
            if (N_EVENT_INDICATORS > 0) {
                if (!indicators_at(instance, reached, x_new, z_new)) goto diverged;
                if (crossed(z, z_new)) { /* a state event inside the step: integrate to it instead */
                    double to_event = locate_crossing(instance, time, x, z, step, x_new);
                    if (to_event < 0.0) goto diverged;
                    reached = time + to_event;
                    event = 1;
                }
            }
            if (!assertions_hold(instance, reached, x_new)) {
                /* the model leaves its domain here: a retry of the same step fails again, so the FMU
                   asks to terminate (fmpy's simulate_fmu retries a Discard forever otherwise) */
                instance->assertion_failed = 1;
                return STATUS_DISCARD;
            }
            time = reached;
            memcpy(x, x_new, sizeof x);
            if (event) {
                int states_changed;
                Status status;
                memcpy(values + FIRST_STATE, x, sizeof(double) * N_STATES);
                values[VR_TIME] = time;
                status = event_iteration(instance, 0, 0, &states_changed);
                if (status != STATUS_OK) return status;
                memcpy(x, values + FIRST_STATE, sizeof(double) * N_STATES);
                next_event = model_next_event_time(values);
                if (!rhs(instance, time, x, k[0]) || !indicators_at(instance, time, x, z)) goto diverged;
            } else {
                memcpy(k[0], k[RK_STAGES - 1], sizeof k[0]);
                memcpy(z, z_new, sizeof z);
                if (!last || step >= h) h = step * factor; /* a step clipped to the target says little about h */
            }
        } else {
            h = step * factor;
        }
        if (h < 1e-14 * fmax(1.0, fabs(time))) {
            log_error(instance, "doStep: step size underflow (%g s) at time %.17g", h, time);
            return fail(instance, STATUS_ERROR);
        }
        if (++steps > MAX_STEPS_PER_COMMUNICATION_STEP) {
            log_error(instance, "doStep: more than %d integration steps between %.17g and %.17g", MAX_STEPS_PER_COMMUNICATION_STEP,
                      current_time, target);
            return fail(instance, STATUS_ERROR);
        }
    }
    memcpy(values + FIRST_STATE, x, sizeof(double) * N_STATES);
    values[VR_TIME] = target;
    instance->s.step_size_hint = h;
    instance->s.outputs_valid = 0;
    return STATUS_OK;

diverged:
    if (instance->step_rejected) { /* the model refused the step, and said why */
        instance->step_rejected = 0;
        return STATUS_DISCARD;
    }
    log_error(instance, "doStep: the state derivatives became NaN or infinite at time %.17g (the solution diverged)", time);
    return fail(instance, STATUS_ERROR);
}

/* ---- events ---- */

Status event_iteration(Instance *instance, int initial, int terminal, int *states_changed) {
    double *values = instance->s.values;
    double before[N_STATES_ALLOC + N_DISCRETE + 1];
    *states_changed = 0;
    if (N_DISCRETE == 0) return STATUS_OK;
    for (int iteration = 0; iteration < MAX_EVENT_ITERATIONS; iteration++) {
        int discrete_changed, moved;
        memcpy(before, values + FIRST_STATE, sizeof(double) * N_STATES);
        memcpy(before + N_STATES, values + FIRST_DISCRETE, sizeof(double) * N_DISCRETE);
        if (model_event_update(values, initial, terminal) != 0) {
            log_error(instance, "event update failed at time %.17g", values[VR_TIME]);
            return fail(instance, STATUS_ERROR);
        }
        instance->s.outputs_valid = 0;
        moved = memcmp(before, values + FIRST_STATE, sizeof(double) * N_STATES) != 0;
        discrete_changed = memcmp(before + N_STATES, values + FIRST_DISCRETE, sizeof(double) * N_DISCRETE) != 0;
        *states_changed |= moved;
        if (!moved && !discrete_changed) return STATUS_OK;
    }
    log_error(instance, "the event iteration at time %.17g did not settle after %d iterations (discrete variables "
              "keep changing)", values[VR_TIME], MAX_EVENT_ITERATIONS);
    return fail(instance, STATUS_ERROR);
}

Status get_event_indicators(Instance *instance, const char *function, double z[], size_t n) {
    const double *values = instance->s.values;
    double all[N_EVENT_INDICATORS_ALLOC];
    if (n != N_EVENT_INDICATORS || (n > 0 && !z)) {
        log_error(instance, "%s: %zu event indicators asked for%s; this FMU has %d", function, n,
                  n > 0 && !z ? " into a NULL array" : "", N_EVENT_INDICATORS);
        return STATUS_ERROR;
    }
    if (!indicators_at(instance, values[VR_TIME], values + FIRST_STATE, all)) {
        log_error(instance, "%s: evaluation failed at time %.17g", function, values[VR_TIME]);
        return fail(instance, STATUS_ERROR);
    }
    memcpy(z, all, sizeof(double) * n);
    return STATUS_OK;
}

Status update_discrete_states(Instance *instance, int *states_changed, int *next_time_defined, double *next_time) {
    Status status = event_iteration(instance, 0, 0, states_changed);
    double next = model_next_event_time(instance->s.values);
    *next_time_defined = isfinite(next);
    *next_time = *next_time_defined ? next : 0.0;
    return status;
}

Status terminate_events(Instance *instance) {
    int states_changed;
    return event_iteration(instance, 0, 1, &states_changed);
}

/* ---- Model Exchange ---- */

Status set_time(Instance *instance, double time) {
    instance->s.values[VR_TIME] = time;
    instance->s.outputs_valid = 0;
    return STATUS_OK;
}

/* The argument errors of the state-vector functions change nothing, so they leave the state as it is. */
static int check_count(Instance *instance, const char *function, const double *array, size_t n) {
    if (n > 0 && !array) {
        log_error(instance, "%s: the array is NULL (nx = %zu)", function, n);
        return 0;
    }
    if (n == N_STATES) return 1;
    log_error(instance, "%s: nx = %zu; expected %d", function, n, N_STATES);
    return 0;
}

Status set_continuous_states(Instance *instance, const char *function, const double x[], size_t n) {
    if (!check_count(instance, function, x, n)) return STATUS_ERROR;
    memcpy(instance->s.values + FIRST_STATE, x, sizeof(double) * N_STATES);
    instance->s.outputs_valid = 0;
    return STATUS_OK;
}

Status get_continuous_states(Instance *instance, const char *function, double x[], size_t n) {
    if (!check_count(instance, function, x, n)) return STATUS_ERROR;
    memcpy(x, instance->s.values + FIRST_STATE, sizeof(double) * N_STATES);
    return STATUS_OK;
}

Status get_derivatives(Instance *instance, const char *function, double dx[], size_t n) {
    Status status;
    if (!check_count(instance, function, dx, n)) return STATUS_ERROR;
    status = update_outputs(instance);
    if (status != STATUS_OK) return status;
    memcpy(dx, instance->s.values + FIRST_DERIVATIVE, sizeof(double) * N_STATES);
    return STATUS_OK;
}

Status get_nominals(Instance *instance, const char *function, double nominals[], size_t n) {
    if (!check_count(instance, function, nominals, n)) return STATUS_ERROR;
    for (size_t i = 0; i < n; i++) nominals[i] = MODEL_VARIABLE_ATTRIBUTES[FIRST_STATE + i].nominal;
    return STATUS_OK;
}

/* ---- FMU state ---- */

Status get_fmu_state(Instance *instance, const char *function, void **state) {
    if (!state) {
        log_error(instance, "%s: the FMU state pointer is NULL", function);
        return STATUS_ERROR;
    }
    if (!*state) *state = instance->memory.allocate(1, sizeof(Snapshot));
    if (!*state) {
        log_error(instance, "%s: out of memory", function);
        return STATUS_ERROR;
    }
    *(Snapshot *)*state = instance->s; /* a state passed back in is overwritten, as the standard allows */
    return STATUS_OK;
}

/* 0 when the snapshot can continue in this instance, else logs why (a corrupted or foreign state). */
static int usable_snapshot(Instance *instance, const char *function, const Snapshot *s) {
    static const ModelState modes[] = {STATE_INSTANTIATED, STATE_INITIALIZATION_MODE, STATE_EVENT_MODE,
                                       STATE_CONTINUOUS_TIME_MODE, STATE_STEP_MODE, STATE_TERMINATED};
    const int co_simulation_only = STATE_STEP_MODE, model_exchange_only = STATE_EVENT_MODE | STATE_CONTINUOUS_TIME_MODE;
    int known_mode = 0;
    for (size_t i = 0; i < sizeof modes / sizeof modes[0]; i++) known_mode |= s->state == modes[i];
    if (!known_mode) {
        log_error(instance, "%s: the FMU state's mode is %d, which is no state an FMU state can be taken in", function,
                  (int)s->state);
        return 0;
    }
    if ((s->state & co_simulation_only && instance->interface_type != INTERFACE_CO_SIMULATION) ||
        (s->state & model_exchange_only && instance->interface_type != INTERFACE_MODEL_EXCHANGE)) {
        log_error(instance, "%s: the FMU state is in %s, which this %s instance has not", function, state_name(s->state),
                  instance->interface_type == INTERFACE_CO_SIMULATION ? "Co-Simulation" : "Model Exchange");
        return 0;
    }
    for (int vr = 0; vr < N_VARIABLES; vr++) {
        if (!isfinite(s->values[vr])) {
            log_error(instance, "%s: the FMU state's %s (vr %d) is %g; expected a finite number", function,
                      MODEL_VARIABLE_NAMES[vr], vr, s->values[vr]);
            return 0;
        }
    }
    for (int i = 0; i < N_STATES; i++) {
        if (!isfinite(s->start_states[i])) {
            log_error(instance, "%s: the FMU state's start value of %s (vr %d) is %g; expected a finite number",
                      function, MODEL_VARIABLE_NAMES[FIRST_STATE + i], FIRST_STATE + i, s->start_states[i]);
            return 0;
        }
    }
    if (!(s->tolerance > 0.0) || !isfinite(s->tolerance) || !(s->step_size_hint >= 0.0) ||
        !isfinite(s->step_size_hint) || !isfinite(s->stop_time) || (s->stop_time_defined & ~1) || (s->outputs_valid & ~1)) {
        log_error(instance, "%s: the FMU state is damaged (tolerance %g, step-size hint %g, stop time %g)", function,
                  s->tolerance, s->step_size_hint, s->stop_time);
        return 0;
    }
    return 1;
}

Status set_fmu_state(Instance *instance, const char *function, const void *state) {
    if (!state) {
        log_error(instance, "%s: the FMU state is NULL", function);
        return STATUS_ERROR;
    }
    if (!usable_snapshot(instance, function, state)) return STATUS_ERROR;
    instance->s = *(const Snapshot *)state;
    return STATUS_OK;
}

void free_fmu_state(Instance *instance, void **state) {
    if (!state) return;
    if (*state) instance->memory.release(*state);
    *state = NULL;
}

/* The serialised form: a header, the snapshot's fields one by one in the host's byte order, and
 * the CRC-32 of all bytes before it (the header included). */
static const char FORMAT_TOKEN[8] = {'d', 'i', 'p', 'c', 'S', 'T', 'A', 'T'};
#define FORMAT_VERSION 2u /* 2: the start values of the states, and the checksum */
#define TOKEN_FIELD 64 /* instantiation token, zero-padded */
#define HEADER_SIZE (sizeof FORMAT_TOKEN + 2 * sizeof(uint32_t) + sizeof(uint64_t) + TOKEN_FIELD)
#define CHECKSUMMED_SIZE (HEADER_SIZE + (N_VARIABLES + N_STATES + 3) * sizeof(double) + 3 * sizeof(int32_t))
#define SERIALIZED_SIZE (CHECKSUMMED_SIZE + sizeof(uint32_t))

/* CRC-32 of ISO-HDLC (zlib's, polynomial 0xEDB88320 reflected): any change of up to 32 consecutive
 * bits, hence of one byte, changes it. Bitwise: a state is serialised rarely, and this needs no table. */
static uint32_t crc32_of(const unsigned char bytes[], size_t size) {
    uint32_t crc = 0xFFFFFFFFu;
    for (size_t i = 0; i < size; i++) {
        crc ^= bytes[i];
        for (int bit = 0; bit < 8; bit++) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
    }
    return crc ^ 0xFFFFFFFFu;
}

typedef struct {
    unsigned char *bytes;
    const unsigned char *source;
    size_t offset;
} Cursor;

static void put(Cursor *cursor, const void *value, size_t size) {
    memcpy(cursor->bytes + cursor->offset, value, size);
    cursor->offset += size;
}

static void take(Cursor *cursor, void *value, size_t size) {
    memcpy(value, cursor->source + cursor->offset, size);
    cursor->offset += size;
}

Status serialized_fmu_state_size(Instance *instance, const char *function, size_t *size) {
    if (!size) {
        log_error(instance, "%s: size is NULL", function);
        return STATUS_ERROR;
    }
    *size = SERIALIZED_SIZE;
    return STATUS_OK;
}

Status serialize_fmu_state(Instance *instance, const char *function, const void *state, unsigned char bytes[],
                           size_t size) {
    const Snapshot *s = state;
    Cursor cursor = {bytes, NULL, 0};
    uint32_t version = FORMAT_VERSION, n_variables = N_VARIABLES;
    uint64_t total = SERIALIZED_SIZE;
    char token[TOKEN_FIELD] = {0};
    int32_t flags[3];
    uint32_t checksum;
    if (!state || !bytes) {
        log_error(instance, "%s: %s is NULL", function, state ? "serializedState" : "FMUstate");
        return STATUS_ERROR;
    }
    if (size != SERIALIZED_SIZE) {
        log_error(instance, "%s: size = %zu; expected %zu (from SerializedFMUstateSize)", function, size,
                  (size_t)SERIALIZED_SIZE);
        return STATUS_ERROR;
    }
    strncpy(token, INSTANTIATION_TOKEN, TOKEN_FIELD - 1);
    flags[0] = s->stop_time_defined, flags[1] = (int32_t)s->state, flags[2] = s->outputs_valid;
    put(&cursor, FORMAT_TOKEN, sizeof FORMAT_TOKEN);
    put(&cursor, &version, sizeof version);
    put(&cursor, &n_variables, sizeof n_variables);
    put(&cursor, &total, sizeof total);
    put(&cursor, token, sizeof token);
    put(&cursor, s->values, sizeof s->values);
    put(&cursor, s->start_states, sizeof(double) * N_STATES);
    put(&cursor, &s->step_size_hint, sizeof(double));
    put(&cursor, &s->tolerance, sizeof(double));
    put(&cursor, &s->stop_time, sizeof(double));
    put(&cursor, flags, sizeof flags);
    checksum = crc32_of(bytes, CHECKSUMMED_SIZE);
    put(&cursor, &checksum, sizeof checksum);
    return STATUS_OK;
}

Status deserialize_fmu_state(Instance *instance, const char *function, const unsigned char bytes[], size_t size,
                             void **state) {
    Cursor cursor = {NULL, bytes, 0};
    char format[sizeof FORMAT_TOKEN], token[TOKEN_FIELD] = {0};
    uint32_t version, n_variables;
    uint64_t total;
    int32_t flags[3];
    uint32_t checksum, computed;
    Snapshot s;
    if (!bytes || !state) {
        log_error(instance, "%s: %s is NULL", function, bytes ? "FMUstate" : "serializedState");
        return STATUS_ERROR;
    }
    if (size < HEADER_SIZE) {
        log_error(instance, "%s: size = %zu is shorter than the header of a serialised state (%zu bytes)", function,
                  size, (size_t)HEADER_SIZE);
        return STATUS_ERROR;
    }
    take(&cursor, format, sizeof format);
    take(&cursor, &version, sizeof version);
    take(&cursor, &n_variables, sizeof n_variables);
    take(&cursor, &total, sizeof total);
    take(&cursor, token, sizeof token);
    if (memcmp(format, FORMAT_TOKEN, sizeof format) != 0) {
        log_error(instance, "%s: not a serialised state of a dipc-suite FMU (no format token)", function);
        return STATUS_ERROR;
    }
    if (version != FORMAT_VERSION) {
        log_error(instance, "%s: serialised state format version %u; this FMU reads version %u", function, version,
                  FORMAT_VERSION);
        return STATUS_ERROR;
    }
    token[TOKEN_FIELD - 1] = '\0';
    if (strcmp(token, INSTANTIATION_TOKEN) != 0) {
        log_error(instance, "%s: the state was serialised by another FMU (instantiation token %s; expected %s)",
                  function, token, INSTANTIATION_TOKEN);
        return STATUS_ERROR;
    }
    if (n_variables != N_VARIABLES || total != SERIALIZED_SIZE || size != SERIALIZED_SIZE) {
        log_error(instance, "%s: size = %zu (header: %llu bytes, %u variables); expected %zu bytes, %d variables%s",
                  function, size, (unsigned long long)total, n_variables, (size_t)SERIALIZED_SIZE, N_VARIABLES,
                  size < total ? " (the state is truncated)" : "");
        return STATUS_ERROR;
    }
    memcpy(&checksum, bytes + CHECKSUMMED_SIZE, sizeof checksum);
    computed = crc32_of(bytes, CHECKSUMMED_SIZE);
    if (checksum != computed) {
        log_error(instance, "%s: checksum mismatch: the state's CRC-32 is %08x, its bytes give %08x (the state was "
                  "damaged)", function, (unsigned)checksum, (unsigned)computed);
        return STATUS_ERROR;
    }
    take(&cursor, s.values, sizeof s.values);
    take(&cursor, s.start_states, sizeof(double) * N_STATES);
    take(&cursor, &s.step_size_hint, sizeof(double));
    take(&cursor, &s.tolerance, sizeof(double));
    take(&cursor, &s.stop_time, sizeof(double));
    take(&cursor, flags, sizeof flags);
    s.stop_time_defined = flags[0], s.state = (ModelState)flags[1], s.outputs_valid = flags[2];
    if (!usable_snapshot(instance, function, &s)) return STATUS_ERROR;
    *state = NULL;
    if (get_fmu_state(instance, function, state) != STATUS_OK) return STATUS_ERROR;
    *(Snapshot *)*state = s;
    return STATUS_OK;
}
