/* Generic core of every dipc-suite FMU: one instance type, the FMI state machine, access rules
 * by variable group, directional derivatives, the embedded Runge-Kutta integrator of
 * Co-Simulation, and FMU state copies. fmi2Functions.c and fmi3Functions.c are thin adapters.
 *
 * The model part is generated (model_config.h, model.c) and provides the functions declared
 * at the end of this file. All variables live in one array indexed by value reference. */
#ifndef DIPC_FMU_CORE_H
#define DIPC_FMU_CORE_H

#include <stddef.h>
#include "model_config.h"

typedef enum { STATUS_OK = 0, STATUS_WARNING, STATUS_DISCARD, STATUS_ERROR, STATUS_FATAL } Status;

typedef enum {
    STATE_INSTANTIATED = 1 << 0,
    STATE_INITIALIZATION_MODE = 1 << 1,
    STATE_EVENT_MODE = 1 << 2,
    STATE_CONTINUOUS_TIME_MODE = 1 << 3,
    STATE_STEP_MODE = 1 << 4,
    STATE_TERMINATED = 1 << 5,
    STATE_FAILED = 1 << 6
} ModelState;

#define ANY_STATE_BUT_FAILED (STATE_INSTANTIATED | STATE_INITIALIZATION_MODE | STATE_EVENT_MODE | \
    STATE_CONTINUOUS_TIME_MODE | STATE_STEP_MODE | STATE_TERMINATED)
#define ANY_STATE (ANY_STATE_BUT_FAILED | STATE_FAILED)

typedef enum { INTERFACE_MODEL_EXCHANGE, INTERFACE_CO_SIMULATION } InterfaceType;

typedef void (*LogMessage)(void *environment, Status status, const char *category, const char *message);

/* The host's allocator (FMI 2 allocateMemory / freeMemory); calloc and free when it gives none. */
typedef struct {
    void *(*allocate)(size_t count, size_t size); /* zero-filled, as calloc */
    void (*release)(void *pointer);
} Memory;

/* Dormand-Prince 5(4): seven stages, first same as last. */
#define RK_STAGES 7

/* Everything the continuation of a simulation depends on: what an FMU state holds. */
typedef struct {
    double values[N_VARIABLES];
    /* the states as set before the end of initialisation (start values, or what the host set):
     * the initialisation starts from these each time it runs (in Initialization Mode after any
     * setter), so that its result depends on the values set, not on when they were read */
    double start_states[N_STATES_ALLOC];
    double step_size_hint;     /* last step size the error control proposed, 0 = none yet */
    double tolerance;          /* relative and absolute, from set-up or DEFAULT_TOLERANCE */
    double stop_time;
    int stop_time_defined;
    ModelState state;
    int outputs_valid;         /* derivatives and algebraics agree with time, states, inputs */
} Snapshot;

typedef struct {
    Snapshot s;
    InterfaceType interface_type;
    char *instance_name;
    LogMessage log;
    void *log_environment;
    int logging_on;
    Memory memory;
    double stages[RK_STAGES][N_STATES_ALLOC];
    int step_rejected;         /* the model refused the step (algebraic loop unsolved): Discard, logged */
    int assertion_failed;      /* the last doStep ended at a failed assertion: the FMU asks to terminate */
} Instance;

/* memory may be NULL (calloc and free), or have NULL members (each replaced by its standard one). */
Instance *instance_new(const char *name, InterfaceType type, LogMessage log, void *environment, int logging_on,
                       const Memory *memory);
void instance_free(Instance *instance);
void instance_reset(Instance *instance);

void log_error(Instance *instance, const char *format, ...);
void log_info(Instance *instance, const char *format, ...);

/* Returns 1 and logs "Illegal call sequence" when the instance's state is not in allowed. */
int illegal_call(Instance *instance, const char *function, int allowed);

/* Every value is stored as a double; the type says which FMI accessor may read or write it. */
typedef enum { VARIABLE_REAL, VARIABLE_INTEGER, VARIABLE_BOOLEAN } VariableType;

Status get_float64(Instance *instance, const char *function, const unsigned int vr[], size_t n, double value[]);
Status set_float64(Instance *instance, const char *function, const unsigned int vr[], size_t n, const double value[]);
/* get/set of variables of one type; a value outside the variable's [min, max] is refused */
Status get_values(Instance *instance, const char *function, VariableType type, const unsigned int vr[], size_t n,
                  double value[]);
Status set_values(Instance *instance, const char *function, VariableType type, const unsigned int vr[], size_t n,
                  const double value[]);
/* 1 (and logged) when vr holds an input of this discrete type while the instance is in Continuous-Time
 * Mode, where FMI 2.0 and 3.0 let only continuous inputs change; how_to_event_mode names the call that
 * leaves it, e.g. "fmi2EnterEventMode" */
int discrete_input_in_continuous_time(Instance *instance, const char *function, VariableType type,
                                      const unsigned int vr[], size_t n, const char *how_to_event_mode);
Status enter_initialization(Instance *instance, double tolerance, int tolerance_defined, double start_time,
                            double stop_time, int stop_time_defined);
Status exit_initialization(Instance *instance);

/* sensitivity = J seed (directional) and sensitivity = J^T seed (adjoint), J = d unknowns/d knowns:
 * in Initialization Mode the knowns are the parameters, inputs and exact start values and J goes
 * through the calculated parameters, start expressions, initial equations and loops (at the
 * initialisation's solution for the values set so far); afterwards the knowns are the states
 * and inputs. */
Status directional_derivative(Instance *instance, const char *function, const unsigned int unknowns[],
                              size_t n_unknowns, const unsigned int knowns[], size_t n_knowns,
                              const double seed[], double sensitivity[]);
Status adjoint_derivative(Instance *instance, const char *function, const unsigned int unknowns[],
                          size_t n_unknowns, const unsigned int knowns[], size_t n_knowns,
                          const double seed[], double sensitivity[]);

Status do_step(Instance *instance, double current_time, double step_size);

Status set_time(Instance *instance, double time);
Status set_continuous_states(Instance *instance, const char *function, const double x[], size_t n);
Status get_continuous_states(Instance *instance, const char *function, double x[], size_t n);
Status get_derivatives(Instance *instance, const char *function, double dx[], size_t n);
Status get_nominals(Instance *instance, const char *function, double nominals[], size_t n);

/* ---- events ---- */
/* The event iteration: model_event_update until the discrete variables and states settle;
 * *states_changed tells whether a reinit changed the states. */
Status event_iteration(Instance *instance, int initial, int terminal, int *states_changed);
Status get_event_indicators(Instance *instance, const char *function, double z[], size_t n);
/* Model Exchange's event update: the whole iteration at once; the next sample instant, if any. */
Status update_discrete_states(Instance *instance, int *states_changed, int *next_time_defined, double *next_time);
/* terminal() is true in the last event update, which fmiXTerminate runs. */
Status terminate_events(Instance *instance);

/* FMU state copies, shared by fmiXGetFMUstate and friends; *state is a Snapshot. A serialised
 * state starts with a header (format token, format version, size, instantiation token) and ends
 * with the CRC-32 of everything before it: a state of another build or another format, a
 * truncated one or one whose bytes changed is refused with the reason. */
Status get_fmu_state(Instance *instance, const char *function, void **state);
Status set_fmu_state(Instance *instance, const char *function, const void *state);
void free_fmu_state(Instance *instance, void **state);
Status serialized_fmu_state_size(Instance *instance, const char *function, size_t *size);
Status serialize_fmu_state(Instance *instance, const char *function, const void *state, unsigned char bytes[],
                           size_t size);
Status deserialize_fmu_state(Instance *instance, const char *function, const unsigned char bytes[], size_t size,
                             void **state);

/* ---- provided by the generated model.c ---- */
extern const char *const MODEL_VARIABLE_NAMES[N_VARIABLES];
extern const double MODEL_START_VALUES[N_VARIABLES];
/* ---- provided by the generated model_variables.c ---- */
typedef struct {
    VariableType type;
    double min, max;  /* -INFINITY, INFINITY when unbounded */
    double nominal;
    int final;        /* a final parameter: never settable */
} VariableAttributes;
extern const VariableAttributes MODEL_VARIABLE_ATTRIBUTES[N_VARIABLES];
/* xdot = f(t, x, u, p); 0 on success, 1 when the evaluation failed, 2 + k when Newton did not
 * solve the algebraic loops (MODEL_LOOP_EQUATIONS[k] is the equation it missed) */
int model_derivatives(double time, const double x[], const double u[], const double p[], double xdot[]);
/* xdot and the algebraic variables, written into values at their value references; returns as
 * model_derivatives */
int model_evaluate(double values[]);
extern const char *const MODEL_LOOP_EQUATIONS[];
/* dense d[xdot; z]/d[x; u], column-major, N_STATES + N_ALGEBRAICS rows */
int model_jacobian(const double values[], double jacobian[]);
/* dense d[pc; x0; xdot; z]/d[x; u; p] of Initialization Mode (fmu/initial_unknowns.py), column-major,
 * N_CALCULATED_PARAMETERS + 2 N_STATES + N_ALGEBRAICS rows, at the initialisation's solution in values */
int model_initial_jacobian(const double values[], double jacobian[]);
/* the model's assertions at (t, x, u, p): 0 when all hold, 1 when the evaluation failed,
 * 2 + k when assertion k fails (its message is MODEL_CHECK_MESSAGES[k]) */
int model_check(double time, const double x[], const double u[], const double p[]);
extern const char *const MODEL_CHECK_MESSAGES[];
/* the states at the start (initial equations by Newton), written into values: 0 on success,
 * 1 when the evaluation failed, 2 + k when Newton stopped with residual k (the largest, of
 * size *residual_norm) not met; MODEL_INITIAL_EQUATIONS[k] is its equation */
int model_initialise(double values[], double *residual_norm);
extern const char *const MODEL_INITIAL_EQUATIONS[];
/* the N_EVENT_INDICATORS indicators at (time, x, u, p) (p followed by the discrete variables) */
int model_event_indicators(double time, const double x[], const double u[], const double p[], double z[]);
/* one event iteration in place: reinit'ed states and updated discrete variables */
int model_event_update(double values[], int initial, int terminal);
/* the memories of the discrete part set from the current values, no event happening */
int model_event_reset(double values[]);
/* the next sample instant (s), INFINITY when there is none */
double model_next_event_time(const double values[]);

#endif
