/*
 * A small hand-written FMI 2.0 FMU for the runner's own tests (runner/tests/c_test_fmu.rs): a first-order
 * lag T x' = u - x, y = x, with both interfaces. It is independent of the fmu crate so that the
 * loading layer is tested against an FMU that was not produced by our own exporter, and it has
 * switches to exercise what the runner must handle: a wrong GUID, fmi2Error with a message,
 * fmi2Discard, fmi2Fatal, long log messages, and the calls made when an instance is dropped.
 *
 * Variables (value references per type):
 *   Real    0 x      output, the state (start 1)        Integer 0 n_steps  output, steps taken
 *   Real    1 der_x  its derivative                      Boolean 0 flag     parameter (start false)
 *   Real    2 u      input (start 0)                     String  0 label    parameter (start "lag")
 *   Real    3 T      parameter, time constant [s] > 0    String  1 trace    parameter: file that records
 *   Real    4 h_max  parameter, longest accepted step          fmi2Terminate / fmi2FreeInstance
 * Event indicator 0: x - 0.5.
 *
 * Build with -DOMIT_SOME_FUNCTIONS to get a library that lacks fmi2SetupExperiment and all the
 * functions after it (for the missing-symbol test), with -DFMI_VERSION='"..."' or
 * -DTYPES_PLATFORM='"..."' to get a library that reports another version or platform.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <stddef.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef const char *fmi2String;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;
typedef struct {
    fmi2Boolean newDiscreteStatesNeeded;
    fmi2Boolean terminateSimulation;
    fmi2Boolean nominalsOfContinuousStatesChanged;
    fmi2Boolean valuesOfContinuousStatesChanged;
    fmi2Boolean nextEventTimeDefined;
    fmi2Real nextEventTime;
} fmi2EventInfo;

#define EXPORT __attribute__((visibility("default")))
#define GUID "{8c4e810f-3df3-4a00-8276-176fa3c9f000}"

typedef struct {
    fmi2CallbackFunctions cb;
    char name[64];
    double t, x, u, T, h_max, last_successful_time;
    int n_steps, flag;
    char label[2048];
    char trace[1024];
} Lag;

#define LOG(c, status, category, ...) \
    (c)->cb.logger((c)->cb.componentEnvironment, (c)->name, status, category, __VA_ARGS__)

static void trace(Lag *c, const char *what) {
    if (c->trace[0] == '\0') return;
    FILE *f = fopen(c->trace, "a");
    if (f) {
        fprintf(f, "%s\n", what);
        fclose(f);
    }
}

/* Overridable to test the runner's checks of the two strings (FMI 2.0 section 2.1.4). */
#ifndef TYPES_PLATFORM
#define TYPES_PLATFORM "default"
#endif
#ifndef FMI_VERSION
#define FMI_VERSION "2.0"
#endif
EXPORT const char *fmi2GetTypesPlatform(void) { return TYPES_PLATFORM; }
EXPORT const char *fmi2GetVersion(void) { return FMI_VERSION; }

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)c; (void)on; (void)n; (void)cats;
    return fmi2OK;
}

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String resources, const fmi2CallbackFunctions *cb,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)type; (void)visible;
    if (cb == NULL || cb->logger == NULL || cb->allocateMemory == NULL) return NULL;
    if (guid == NULL || strcmp(guid, GUID) != 0) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logError",
                   "wrong GUID \"%s\", expected \"%s\"", guid ? guid : "(null)", GUID);
        return NULL;
    }
    if (resources == NULL || strncmp(resources, "file://", 7) != 0) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logError",
                   "fmuResourceLocation \"%s\" is not a file:// URI", resources ? resources : "(null)");
        return NULL;
    }
    Lag *c = (Lag *)cb->allocateMemory(1, sizeof(Lag));
    if (c == NULL) return NULL;
    c->cb = *cb;
    snprintf(c->name, sizeof c->name, "%s", name ? name : "");
    c->x = 1.0; c->u = 0.0; c->T = 1.0; c->h_max = 1e300;
    snprintf(c->label, sizeof c->label, "lag");
    if (loggingOn) LOG(c, fmi2OK, "logAll", "resources at %s", resources);
    return c;
}

EXPORT void fmi2FreeInstance(fmi2Component comp) {
    Lag *c = (Lag *)comp;
    if (c == NULL) return;
    trace(c, "fmi2FreeInstance");
    c->cb.freeMemory(c);
}

#ifndef OMIT_SOME_FUNCTIONS

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean tolDef, fmi2Real tol,
                                      fmi2Real start, fmi2Boolean stopDef, fmi2Real stop) {
    Lag *c = (Lag *)comp;
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    c->t = start;
    return fmi2OK;
}
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component comp) { (void)comp; return fmi2OK; }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component comp) { (void)comp; return fmi2OK; }
EXPORT fmi2Status fmi2Terminate(fmi2Component comp) { trace((Lag *)comp, "fmi2Terminate"); return fmi2OK; }
EXPORT fmi2Status fmi2Reset(fmi2Component comp) {
    Lag *c = (Lag *)comp;
    c->x = 1.0; c->u = 0.0; c->T = 1.0; c->n_steps = 0;
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Lag *c = (Lag *)comp;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 0: v[i] = c->x; break;
        case 1: v[i] = (c->u - c->x) / c->T; break;
        case 2: v[i] = c->u; break;
        case 3: v[i] = c->T; break;
        case 4: v[i] = c->h_max; break;
        default:
            LOG(c, fmi2Error, "logError", "fmi2GetReal: unknown value reference %u", vr[i]);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Lag *c = (Lag *)comp;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case 0: c->x = v[i]; break;
        case 2:
            if (isnan(v[i])) {
                LOG(c, fmi2Fatal, "logError", "u is NaN: the model state is corrupted");
                return fmi2Fatal;
            }
            c->u = v[i];
            break;
        case 3:
            if (!(v[i] > 0.0)) {
                LOG(c, fmi2Error, "logError", "T = %g s is not allowed: the time constant must be > 0", v[i]);
                return fmi2Error;
            }
            c->T = v[i];
            break;
        case 4: c->h_max = v[i]; break;
        default:
            LOG(c, fmi2Error, "logError", "fmi2SetReal: value reference %u cannot be set", vr[i]);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Lag *c = (Lag *)comp;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return fmi2Error;
        v[i] = c->n_steps;
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)comp; (void)vr; (void)v;
    return n == 0 ? fmi2OK : fmi2Error;
}
EXPORT fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Lag *c = (Lag *)comp;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return fmi2Error;
        v[i] = c->flag;
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Lag *c = (Lag *)comp;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return fmi2Error;
        c->flag = v[i];
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    Lag *c = (Lag *)comp;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 0) v[i] = c->label;
        else if (vr[i] == 1) v[i] = c->trace;
        else return fmi2Error;
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    Lag *c = (Lag *)comp;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 0) {
            snprintf(c->label, sizeof c->label, "%s", v[i]);
            /* Echo it: a way for the tests to get a long formatted message through the logger. */
            LOG(c, fmi2OK, "logAll", "label set to '%s' (%d characters)", c->label, (int)strlen(c->label));
        } else if (vr[i] == 1) {
            snprintf(c->trace, sizeof c->trace, "%s", v[i]);
        } else {
            return fmi2Error;
        }
    }
    return fmi2OK;
}

/* Model Exchange */
EXPORT fmi2Status fmi2EnterEventMode(fmi2Component comp) { (void)comp; return fmi2OK; }
EXPORT fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *info) {
    (void)comp;
    info->newDiscreteStatesNeeded = 0;
    info->terminateSimulation = 0;
    info->nominalsOfContinuousStatesChanged = 0;
    info->valuesOfContinuousStatesChanged = 0;
    info->nextEventTimeDefined = 1;
    info->nextEventTime = 2.5;
    return fmi2OK;
}
EXPORT fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp) { (void)comp; return fmi2OK; }
EXPORT fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp, fmi2Boolean noPrior,
                                              fmi2Boolean *enterEventMode, fmi2Boolean *terminate) {
    (void)comp; (void)noPrior;
    *enterEventMode = 0;
    *terminate = 0;
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real t) { ((Lag *)comp)->t = t; return fmi2OK; }
EXPORT fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx) {
    if (nx != 1) return fmi2Error;
    ((Lag *)comp)->x = x[0];
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real dx[], size_t nx) {
    Lag *c = (Lag *)comp;
    if (nx != 1) return fmi2Error;
    dx[0] = (c->u - c->x) / c->T;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real z[], size_t nz) {
    Lag *c = (Lag *)comp;
    if (nz != 1) return fmi2Error;
    z[0] = c->x - 0.5;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx) {
    if (nx != 1) return fmi2Error;
    x[0] = ((Lag *)comp)->x;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real n[], size_t nx) {
    (void)comp;
    if (nx != 1) return fmi2Error;
    n[0] = 1.0;
    return fmi2OK;
}

/* Co-Simulation: the exact solution over the step for the held input u. */
EXPORT fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noPrior) {
    Lag *c = (Lag *)comp;
    (void)noPrior;
    if (h > c->h_max) {
        LOG(c, fmi2Warning, "logStatusDiscard", "step %g s is longer than h_max = %g s", h, c->h_max);
        c->last_successful_time = t;
        return fmi2Discard;
    }
    c->x = c->u + (c->x - c->u) * exp(-h / c->T);
    c->t = t + h;
    c->last_successful_time = c->t;
    c->n_steps++;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component comp, fmi2StatusKind s, fmi2Real *v) {
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *v = ((Lag *)comp)->last_successful_time;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component comp, fmi2StatusKind s, fmi2Boolean *v) {
    (void)comp;
    if (s != fmi2Terminated) return fmi2Discard;
    *v = 0;
    return fmi2OK;
}

#endif /* OMIT_SOME_FUNCTIONS */
