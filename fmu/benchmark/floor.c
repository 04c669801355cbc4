/* Benchmark harness, linked with an FMU's shipped sources:
 *   floor rhs N                           seconds per model_derivatives call (the generated right-hand side)
 *   floor hand-rhs N                      seconds per call of the hand-written right-hand side
 *   floor fmu TOL STEP STOP THETA1 GUID   fmi2DoStep loop; prints seconds, RHS calls, final state
 *   floor dp TOL STEP STOP THETA1         the floor: the FMU's own Dormand-Prince (fmu_core's do_step,
 *                                         same tableau, error control and tolerance) called directly,
 *                                         on the hand-written right-hand side; prints as fmu
 *   floor memory N GUID                   heap bytes per initialised instance and per FMU state, over N
 * Unit masses and lengths, g = 9.8 m/s^2, inverted configuration, no input. */
#define _GNU_SOURCE /* mallinfo2 */
#include <malloc.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <time.h>

#include "fmi2Functions.h"
#include "fmu_core.h"

static void dipc_rhs(const double s[6], double ds[6]);

static long rhs_calls = 0;
static int hand_written_rhs = 0; /* the floor: the integrator calls dipc_rhs instead of the generated code */
int __real_model_derivatives(double time, const double x[], const double u[], const double p[], double xdot[]);
int __wrap_model_derivatives(double time, const double x[], const double u[], const double p[], double xdot[]) {
    rhs_calls++;
    if (hand_written_rhs) {
        dipc_rhs(x, xdot);
        return 0;
    }
    return __real_model_derivatives(time, x, u, p, xdot);
}

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* Lagrange's equations of the cart double pendulum, written out by hand: M(q) qdd = b(q, qd). */
static void dipc_rhs(const double s[6], double ds[6]) {
    const double m1 = 1, m2 = 1, m3 = 1, l1 = 1, l2 = 1, g = 9.8;
    double c1 = cos(s[1]), s1 = sin(s[1]), c2 = cos(s[2]), s2 = sin(s[2]);
    double c12 = cos(s[1] + s[2]), s12 = sin(s[1] + s[2]);
    double w1 = s[4], w12 = s[4] + s[5];
    double M[3][3], b[3], det, q[3];
    M[0][0] = m1 + m2 + m3;
    M[0][1] = M[1][0] = (m2 + m3) * l1 * c1 + m3 * l2 * c12;
    M[0][2] = M[2][0] = m3 * l2 * c12;
    M[1][1] = (m2 + m3) * l1 * l1 + m3 * l2 * l2 + 2 * m3 * l1 * l2 * c2;
    M[1][2] = M[2][1] = m3 * l2 * l2 + m3 * l1 * l2 * c2;
    M[2][2] = m3 * l2 * l2;
    b[0] = (m2 + m3) * l1 * s1 * w1 * w1 + m3 * l2 * s12 * w12 * w12;
    b[1] = m3 * l1 * l2 * s2 * s[5] * (2 * w1 + s[5]) + g * ((m2 + m3) * l1 * s1 + m3 * l2 * s12);
    b[2] = -m3 * l1 * l2 * s2 * w1 * w1 + g * m3 * l2 * s12;
    det = M[0][0] * (M[1][1] * M[2][2] - M[1][2] * M[2][1]) - M[0][1] * (M[1][0] * M[2][2] - M[1][2] * M[2][0]) +
          M[0][2] * (M[1][0] * M[2][1] - M[1][1] * M[2][0]);
    for (int k = 0; k < 3; k++) { /* Cramer's rule */
        double A[3][3];
        memcpy(A, M, sizeof A);
        for (int i = 0; i < 3; i++) A[i][k] = b[i];
        q[k] = (A[0][0] * (A[1][1] * A[2][2] - A[1][2] * A[2][1]) - A[0][1] * (A[1][0] * A[2][2] - A[1][2] * A[2][0]) +
                A[0][2] * (A[1][0] * A[2][1] - A[1][1] * A[2][0])) / det;
    }
    ds[0] = s[3], ds[1] = s[4], ds[2] = s[5], ds[3] = q[0], ds[4] = q[1], ds[5] = q[2];
}

static void print_state(const double s[6]) {
    for (int i = 0; i < 6; i++) printf(" %.17g", s[i]);
    printf("\n");
}

static void logger(fmi2ComponentEnvironment e, fmi2String name, fmi2Status status, fmi2String category, fmi2String message, ...) {
    (void)e, (void)name, (void)status, (void)category;
    fprintf(stderr, "%s\n", message);
}

int main(int argc, char **argv) {
    if (argc >= 3 && !strcmp(argv[1], "rhs")) {
        long n = atol(argv[2]);
        double x[6] = {0, 0.5, 0, 0, 0, 0}, u[3] = {0}, p[7] = {1, 1, 1, 1, 1, 9.8, 1}, dx[6], sink = 0, t0 = now();
        for (long i = 0; i < n; i++) {
            x[3] = 1e-9 * i; /* a changing input keeps the call from being hoisted */
            __real_model_derivatives(0.0, x, u, p, dx);
            sink += dx[4];
        }
        printf("%.6g %g\n", (now() - t0) / n, sink);
        return 0;
    }
    if (argc >= 3 && !strcmp(argv[1], "hand-rhs")) {
        long n = atol(argv[2]);
        double x[6] = {0, 0.5, 0, 0, 0, 0}, dx[6], sink = 0, t0 = now();
        for (long i = 0; i < n; i++) {
            x[3] = 1e-9 * i;
            dipc_rhs(x, dx);
            sink += dx[4];
        }
        printf("%.6g %g\n", (now() - t0) / n, sink);
        return 0;
    }
    if (argc >= 6 && !strcmp(argv[1], "dp")) {
        double tol = atof(argv[2]), step = atof(argv[3]), stop = atof(argv[4]), t0;
        long n = (long)llround(stop / step);
        Instance *instance = instance_new("floor", INTERFACE_CO_SIMULATION, NULL, NULL, 0, NULL);
        if (!instance) return 1;
        instance->s.values[FIRST_STATE + 1] = atof(argv[5]);
        if (enter_initialization(instance, tol, 1, 0.0, 0.0, 0) != STATUS_OK || exit_initialization(instance) != STATUS_OK)
            return 1;
        hand_written_rhs = 1;
        rhs_calls = 0;
        t0 = now();
        for (long k = 0; k < n; k++)
            if (do_step(instance, k * step, step) != STATUS_OK) return 1;
        printf("%.9g %ld", now() - t0, rhs_calls);
        print_state(instance->s.values + FIRST_STATE);
        instance_free(instance);
        return 0;
    }
    if (argc >= 7 && !strcmp(argv[1], "fmu")) {
        double tol = atof(argv[2]), step = atof(argv[3]), stop = atof(argv[4]), theta1 = atof(argv[5]);
        fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
        fmi2Component c = fmi2Instantiate("bench", fmi2CoSimulation, argv[6], "", &callbacks, fmi2False, fmi2False);
        fmi2ValueReference vr_states[6] = {FIRST_STATE, FIRST_STATE + 1, FIRST_STATE + 2, FIRST_STATE + 3,
                                           FIRST_STATE + 4, FIRST_STATE + 5};
        fmi2ValueReference vr_theta1 = FIRST_STATE + 1;
        double s[6], t0;
        long n = (long)llround(stop / step);
        if (!c) return 1;
        fmi2SetupExperiment(c, fmi2True, tol, 0.0, fmi2False, 0.0);
        fmi2SetReal(c, &vr_theta1, 1, &theta1);
        fmi2EnterInitializationMode(c);
        fmi2ExitInitializationMode(c);
        rhs_calls = 0;
        t0 = now();
        for (long k = 0; k < n; k++)
            if (fmi2DoStep(c, k * step, step, fmi2True) != fmi2OK) return 1;
        printf("%.9g %ld", now() - t0, rhs_calls);
        fmi2GetReal(c, vr_states, 6, s);
        print_state(s);
        fmi2FreeInstance(c);
        return 0;
    }
    if (argc >= 4 && !strcmp(argv[1], "memory")) {
        /* glibc's count of bytes in use, before and after: what the instances really hold */
        long n = atol(argv[2]);
        fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
        fmi2Component *instances = calloc((size_t)n, sizeof *instances);
        fmi2FMUstate *states = calloc((size_t)n, sizeof *states);
        size_t before = mallinfo2().uordblks, after_instances, after_states;
        for (long i = 0; i < n; i++) {
            instances[i] = fmi2Instantiate("bench", fmi2CoSimulation, argv[3], "", &callbacks, fmi2False, fmi2False);
            if (!instances[i]) return 1;
            fmi2SetupExperiment(instances[i], fmi2False, 0.0, 0.0, fmi2False, 0.0);
            fmi2EnterInitializationMode(instances[i]);
            fmi2ExitInitializationMode(instances[i]);
        }
        after_instances = mallinfo2().uordblks;
        for (long i = 0; i < n; i++)
            if (fmi2GetFMUstate(instances[i], &states[i]) != fmi2OK) return 1;
        after_states = mallinfo2().uordblks;
        printf("%.1f %.1f\n", (double)(after_instances - before) / n, (double)(after_states - after_instances) / n);
        for (long i = 0; i < n; i++) {
            fmi2FreeFMUstate(instances[i], &states[i]);
            fmi2FreeInstance(instances[i]);
        }
        free(states);
        free(instances);
        return 0;
    }
    fprintf(stderr, "usage: floor rhs N | hand-rhs N | fmu TOL STEP STOP THETA1 GUID | dp TOL STEP STOP THETA1 | "
                    "memory N GUID\n");
    return 2;
}
