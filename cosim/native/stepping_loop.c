/* The co-simulation master's stepping loop in C (cosim/native_loop.py builds and calls it).
 *
 * Python prepares the calls of one communication step once (cosim/master.py decides which and
 * in what order); this loop makes them for every step and records the signal bus after each,
 * so a run crosses from Python into native code once instead of several times per step.
 * Every arithmetic operation is the one the Python master does with numpy, in the same order
 * and in IEEE double precision (compiled as ISO C: no contraction into fused multiply-adds), so
 * both loops give the same results to the last bit.
 */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define EXPORT __attribute__((visibility("default")))

/* FMI status values above Warning fail the run, as in the Python loop. */
#define WARNING_STATUS 1

typedef int (*Fmi2Transfer)(void *, const unsigned int *, size_t, double *);
typedef int (*Fmi3Transfer)(void *, const unsigned int *, size_t, double *, size_t);
typedef int (*Fmi2DoStep)(void *, double, double, int);
typedef int (*Fmi3DoStep)(void *, double, double, bool, bool *, bool *, bool *, double *);

enum CallKind { FMI2_TRANSFER = 0, FMI3_TRANSFER = 1, FMI2_DO_STEP = 2, FMI3_DO_STEP = 3, MODIFY_INPUTS = 4 };

/* The modified inputs of one component: gathered from the bus, then delayed, added to (noise
 * and disturbances, full width with zeros elsewhere), saturated (full width, +-inf elsewhere)
 * and recorded, as cosim.master._modifying_feeder does. */
typedef struct {
    size_t width;
    const double *bus;
    const intptr_t *bus_indices; /* width */
    double *buffer;              /* width: what the following set call sends */
    size_t delayed_count;
    const intptr_t *delayed;     /* positions in buffer */
    double *previous;            /* delayed_count: the delayed inputs' values of the last step */
    const double *additive;      /* (step_count + 1) x width, or NULL */
    const double *lower, *upper; /* width each, or NULL */
    double *applied;             /* (step_count + 1) x width: the record of what was set */
} Modifier;

typedef struct {
    int kind;
    void *function;
    void *instance;
    const unsigned int *value_references;
    size_t count;
    double *values;      /* transfer: destination (get) or source (set) */
    double step_size;    /* do step, s */
    Modifier *modifier;  /* MODIFY_INPUTS */
} Call;

typedef struct {
    int64_t step;      /* index of the failing step */
    int32_t call;      /* index of the failing call */
    int32_t status;    /* its FMI status */
    int32_t terminate; /* an FMI 3 FMU asked to terminate */
} Failure;

/* numpy's clip for floating point: maximum then minimum, a NaN passing through both. */
static double clip(double value, double lower, double upper) {
    double raised = value != value ? value : (value > lower ? value : lower);
    return raised != raised ? raised : (raised < upper ? raised : upper);
}

static void modify(Modifier *m, int64_t step) {
    size_t i;
    for (i = 0; i < m->width; i++) m->buffer[i] = m->bus[m->bus_indices[i]];
    for (i = 0; i < m->delayed_count; i++) {
        double held = m->buffer[m->delayed[i]];
        m->buffer[m->delayed[i]] = m->previous[i];
        m->previous[i] = held;
    }
    if (m->additive) {
        const double *row = m->additive + step * m->width;
        for (i = 0; i < m->width; i++) m->buffer[i] = m->buffer[i] + row[i];
    }
    if (m->lower) {
        for (i = 0; i < m->width; i++) m->buffer[i] = clip(m->buffer[i], m->lower[i], m->upper[i]);
    }
    memcpy(m->applied + step * m->width, m->buffer, m->width * sizeof(double));
}

static int make_call(const Call *call, double time, int32_t *terminate) {
    switch (call->kind) {
    case FMI2_TRANSFER:
        return ((Fmi2Transfer)call->function)(call->instance, call->value_references, call->count, call->values);
    case FMI3_TRANSFER:
        return ((Fmi3Transfer)call->function)(call->instance, call->value_references, call->count, call->values,
                                              call->count);
    case FMI2_DO_STEP:
        return ((Fmi2DoStep)call->function)(call->instance, time, call->step_size, 1);
    case FMI3_DO_STEP: {
        bool event_needed = false, terminate_requested = false, early_return = false;
        double last_time = time;
        int status = ((Fmi3DoStep)call->function)(call->instance, time, call->step_size, true, &event_needed,
                                                  &terminate_requested, &early_return, &last_time);
        *terminate = terminate_requested;
        return status;
    }
    default:
        return 0;
    }
}

/* Step from start_time through step_count communication steps of step_size (s), making the
 * calls in order in each, and copy the outputs (the bus's first output_count values) into
 * row step + 1 of record after each step; record's rows and columns are row_stride and
 * column_stride doubles apart (a column-major record is the caller's final layout, so it is
 * never copied again). Returns 0, or 1 with *failure filled in. */
EXPORT int dipc_run_loop(Call *calls, int32_t call_count, int64_t step_count, double start_time,
                         double step_size, const double *outputs, size_t output_count, double *record,
                         int64_t row_stride, int64_t column_stride, Failure *failure) {
    int64_t step;
    int32_t index;
    size_t output;
    for (step = 0; step < step_count; step++) {
        double time = start_time + (double)step * step_size; /* no accumulated rounding */
        for (index = 0; index < call_count; index++) {
            const Call *call = &calls[index];
            int32_t terminate = 0;
            int status;
            if (call->kind == MODIFY_INPUTS) {
                modify(call->modifier, step);
                continue;
            }
            status = make_call(call, time, &terminate);
            if (status > WARNING_STATUS || terminate) {
                failure->step = step;
                failure->call = index;
                failure->status = status;
                failure->terminate = terminate;
                return 1;
            }
        }
        if (column_stride == 1) {
            memcpy(record + (step + 1) * row_stride, outputs, output_count * sizeof(double));
        } else {
            for (output = 0; output < output_count; output++) {
                record[(step + 1) * row_stride + (int64_t)output * column_stride] = outputs[output];
            }
        }
    }
    return 0;
}

/* The floor of any master for these FMUs: the same FMI calls (get, set, doStep) and nothing
 * else: no input modified, no status checked, nothing recorded. Returns the statuses OR-ed
 * together, so the calls cannot be optimised away. */
EXPORT int dipc_calls_only(const Call *calls, int32_t call_count, int64_t step_count, double start_time,
                           double step_size) {
    int64_t step;
    int32_t index;
    int status = 0;
    for (step = 0; step < step_count; step++) {
        double time = start_time + (double)step * step_size;
        for (index = 0; index < call_count; index++) {
            int32_t terminate = 0;
            if (calls[index].kind != MODIFY_INPUTS) status |= make_call(&calls[index], time, &terminate);
        }
    }
    return status;
}
