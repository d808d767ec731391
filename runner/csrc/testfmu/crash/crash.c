/*
 * A Co-Simulation FMU that fails at a given time, for the runner's isolation tests
 * (runner/tests/isolate.rs, tests/test_isolation.py): y = t, and at the first fmi2DoStep that
 * starts at or after `fault_at` it does what `mode` says:
 *   0 nothing (steps normally)   1 dereferences NULL (SIGSEGV)   2 abort() (SIGABRT)
 *   3 exit(3)                    4 hangs (never returns)
 *   5 steps normally, but fmi2GetReal dereferences NULL once t >= fault_at (a crash in a read
 *     after the step that reached it)
 * Before failing it logs a warning, so that the tests see the host's messages arrive tagged.
 *
 * Variables: Real 0 y (output, = t), Real 1 fault_at (parameter, s), Integer 0 mode (parameter).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef const char *fmi2String;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef int fmi2StatusKind;
typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))
#define GUID "{0f3c2a61-9d7e-4c55-a1b2-c0ffee000011}"

typedef struct {
    fmi2CallbackFunctions cb;
    char name[64];
    double t, fault_at;
    int mode;
} Crash;

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)c; (void)on; (void)n; (void)cats;
    return fmi2OK;
}

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                                     const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)type; (void)resources; (void)visible; (void)loggingOn;
    if (cb == NULL || guid == NULL || strcmp(guid, GUID) != 0) return NULL;
    Crash *c = (Crash *)cb->allocateMemory(1, sizeof(Crash));
    if (c == NULL) return NULL;
    c->cb = *cb;
    snprintf(c->name, sizeof c->name, "%s", name ? name : "");
    c->fault_at = 1.0;
    return c;
}
EXPORT void fmi2FreeInstance(fmi2Component comp) {
    Crash *c = (Crash *)comp;
    if (c) c->cb.freeMemory(c);
}
EXPORT fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start,
                                      fmi2Boolean stopDef, fmi2Real stop) {
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    ((Crash *)comp)->t = start;
    return fmi2OK;
}
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2Reset(fmi2Component c) { ((Crash *)c)->t = 0.0; return fmi2OK; }

EXPORT fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Crash *c = (Crash *)comp;
    if (c->mode == 5 && c->t >= c->fault_at - 1e-9) { volatile int *null = NULL; *null = 1; }
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 0) v[i] = c->t;
        else if (vr[i] == 1) v[i] = c->fault_at;
        else return fmi2Error;
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Crash *c = (Crash *)comp;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 1) c->fault_at = v[i];
        else return fmi2Error;
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return fmi2Error;
        v[i] = ((Crash *)comp)->mode;
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return fmi2Error;
        ((Crash *)comp)->mode = v[i];
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)c; (void)vr; (void)v;
    return n == 0 ? fmi2OK : fmi2Error;
}
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    (void)c; (void)vr; (void)v;
    return n == 0 ? fmi2OK : fmi2Error;
}
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)c; (void)vr; (void)v;
    return n == 0 ? fmi2OK : fmi2Error;
}
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)c; (void)vr; (void)v;
    return n == 0 ? fmi2OK : fmi2Error;
}

EXPORT fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Crash *c = (Crash *)comp;
    (void)noSetPrior;
    if (c->mode != 0 && c->mode != 5 && t >= c->fault_at - 1e-9) {
        c->cb.logger(c->cb.componentEnvironment, c->name, fmi2Warning, "logStatusWarning",
                     "failing on purpose at t = %g s (mode %d)", t, c->mode);
        switch (c->mode) {
        case 1: { volatile int *null = NULL; *null = 1; break; }
        case 2: abort();
        case 3: exit(3);
        case 4: for (;;) pause();
        }
    }
    c->t = t + h;
    return fmi2OK;
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, fmi2StatusKind k, fmi2Real *v) { (void)c; (void)k; (void)v; return fmi2Error; }
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, fmi2StatusKind k, fmi2Boolean *v) { (void)c; (void)k; (void)v; return fmi2Error; }
