/* A minimal hand-written FMI 2.0 CS FMU for the importer tests: y = k * u, integral z' = u.
 * It exports only part of the API (no FMU-state functions, no input derivatives) and logs with
 * printf-style arguments, to test the variadic logger and "missing only when needed".
 * Faults on request: parameter 4 (fail_get_at) makes fmi2GetReal fail once the FMU's time has
 * reached it, parameter 5 (bad_status_at) makes fmi2DoStep return the invalid status 42 for a
 * step ending at or after it, parameter 8 (end_at) ends the simulation there as FMI 2.0 CS
 * §4.2.3 allows: the step reaching it stops at it and returns fmi2Discard, with
 * fmi2GetBooleanStatus(fmi2Terminated) true and fmi2GetRealStatus(fmi2LastSuccessfulTime)
 * end_at; parameter 9 (discard_at) makes the step reaching it return fmi2Discard without ending
 * the simulation (fmi2Terminated false); compiled with -DGAIN_NO_DOSTEP it lacks fmi2DoStep,
 * with -DGAIN_NO_STATUS it lacks the fmi2Get*Status functions; compiled with -DGAIN_DEP it
 * takes k from gain_dep() of a library shipped next to it.
 * Hostile on request: parameter 10 (log_hostile) > 0 makes every fmi2DoStep log printf formats
 * without their arguments ("%s%s%n", "%n", eight %s), a 10000-byte message and a plain one; parameter 12
 * (crash_mode: 1 segfault, 2 abort, 3 hang) takes effect in the fmi2DoStep of the step ending at
 * or after parameter 11 (crash_at). */
#include <signal.h>
#include <unistd.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void *stepFinished;
    void *componentEnvironment;
} fmi2CallbackFunctions;

typedef struct {
    const fmi2CallbackFunctions *cb;
    char name[64];
    double k, u, z, t, fail_get_at, bad_status_at, end_at, discard_at, log_hostile, crash_at,
        crash_mode;
    int initialized, terminated;
} Gain;

#ifdef GAIN_DEP
double gain_dep(void);
#endif

const char *fmi2GetTypesPlatform(void) { return "default"; }
const char *fmi2GetVersion(void) { return "2.0"; }

fmi2Component fmi2Instantiate(const char *name, int type, const char *guid, const char *res,
                              const fmi2CallbackFunctions *cb, int visible, int logging) {
    (void)visible; (void)logging; (void)res;
    if (type != 1 || strcmp(guid, "{gain-1}") != 0) return NULL;
    Gain *g = (Gain *)cb->allocateMemory(1, sizeof(Gain));
    g->cb = cb;
    snprintf(g->name, sizeof g->name, "%s", name);
    g->k = 2.0;
#ifdef GAIN_DEP
    g->k = gain_dep();
#endif
    g->fail_get_at = 1e300;
    g->bad_status_at = 1e300;
    g->crash_at = 1e300;
    g->end_at = 1e300;
    g->discard_at = 1e300;
    cb->logger(cb->componentEnvironment, name, 0, "logAll", "instantiated %s with k = %.3f (%d%%)",
               name, g->k, 100);
    return g;
}

void fmi2FreeInstance(fmi2Component c) {
    Gain *g = (Gain *)c;
    g->cb->freeMemory(g);
}

int fmi2SetupExperiment(fmi2Component c, int td, double tol, double t0, int sd, double t1) {
    (void)c; (void)td; (void)tol; (void)t0; (void)sd; (void)t1;
    return 0;
}
int fmi2EnterInitializationMode(fmi2Component c) { (void)c; return 0; }
int fmi2ExitInitializationMode(fmi2Component c) { ((Gain *)c)->initialized = 1; return 0; }
int fmi2Terminate(fmi2Component c) { (void)c; return 0; }

int fmi2SetReal(fmi2Component c, const fmi2ValueReference *vr, size_t n, const double *v) {
    Gain *g = (Gain *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 0) g->k = v[i];
        else if (vr[i] == 1) g->u = v[i];
        else if (vr[i] == 4) g->fail_get_at = v[i];
        else if (vr[i] == 5) g->bad_status_at = v[i];
        else if (vr[i] == 10) g->log_hostile = v[i];
        else if (vr[i] == 11) g->crash_at = v[i];
        else if (vr[i] == 12) g->crash_mode = v[i];
        else if (vr[i] == 8) g->end_at = v[i];
        else if (vr[i] == 9) g->discard_at = v[i];
        else {
            g->cb->logger(g->cb->componentEnvironment, g->name, 3, "logStatusError",
                          "fmi2SetReal: value reference %u is not settable", vr[i]);
            return 3;
        }
    }
    return 0;
}

int fmi2GetReal(fmi2Component c, const fmi2ValueReference *vr, size_t n, double *v) {
    Gain *g = (Gain *)c;
    if (g->t >= g->fail_get_at - 1e-9) {
        g->cb->logger(g->cb->componentEnvironment, g->name, 3, "logStatusError",
                      "fmi2GetReal: failing as asked at t = %g", g->t);
        return 3;
    }
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 0: v[i] = g->k; break;
        case 1: v[i] = g->u; break;
        case 2: v[i] = g->k * g->u; break;
        case 3: v[i] = g->z; break;
        case 4: v[i] = g->fail_get_at; break;
        case 5: v[i] = g->bad_status_at; break;
        case 10: v[i] = g->log_hostile; break;
        case 11: v[i] = g->crash_at; break;
        case 12: v[i] = g->crash_mode; break;
        case 8: v[i] = g->end_at; break;
        case 9: v[i] = g->discard_at; break;
        default: return 3;
        }
    }
    return 0;
}

#ifndef GAIN_NO_DOSTEP
int fmi2DoStep(fmi2Component c, double t, double h, int noSet) {
    Gain *g = (Gain *)c;
    (void)noSet;
    if (!g->initialized) {
        g->cb->logger(g->cb->componentEnvironment, g->name, 3, "logStatusError",
                      "fmi2DoStep at t = %g before initialization", t);
        return 3;
    }
    if (t + h >= g->bad_status_at - 1e-9) return 42;
    if (g->log_hostile > 0) {
        void (*log)(void *, const char *, int, const char *, const char *, ...) = g->cb->logger;
        void *env = g->cb->componentEnvironment;
        /* Formats without their arguments: what vsnprintf would read (and %n write) through is
         * whatever the registers and the stack hold. */
        log(env, g->name, 1, "logAll", "%s%s%n");
        log(env, g->name, 1, "logAll", "count: %n");
        log(env, g->name, 1, "logAll", "missing %s%s%s%s%s%s%s%s|%d %.3f %p");
        static char big[10001];
        memset(big, 'x', sizeof big - 1);
        log(env, g->name, 1, "logAll", "big %s", big);
        log(env, g->name, 1, "logAll", "step to t = %g (%s)", t + h, "plain");
    }
    if (t + h >= g->crash_at - 1e-9) {
        if (g->crash_mode == 1) {
            volatile int *nowhere = NULL;
            *nowhere = 1;
        } else if (g->crash_mode == 2) {
            abort();
        } else if (g->crash_mode == 3) {
            for (;;) pause();
        }
    }
    if (g->terminated) return 3;
    if (t + h >= g->discard_at - 1e-9) return 2;
    if (t + h >= g->end_at - 1e-9) {
        /* Ends at end_at: the part of the step up to it is done, the rest is not. */
        g->z += (g->end_at - t) * g->u;
        g->t = g->end_at;
        g->terminated = 1;
        g->cb->logger(g->cb->componentEnvironment, g->name, 0, "logAll",
                      "the simulation ends at t = %g", g->end_at);
        return 2;
    }
    g->z += h * g->u;
    g->t = t + h;
    return 0;
}
#endif

#ifndef GAIN_NO_STATUS
/* fmi2StatusKind: fmi2LastSuccessfulTime = 2, fmi2Terminated = 3. */
int fmi2GetBooleanStatus(fmi2Component c, int kind, int *value) {
    if (kind != 3) return 2;
    *value = ((Gain *)c)->terminated;
    return 0;
}
int fmi2GetRealStatus(fmi2Component c, int kind, double *value) {
    if (kind != 2) return 2;
    *value = ((Gain *)c)->t;
    return 0;
}
#endif
