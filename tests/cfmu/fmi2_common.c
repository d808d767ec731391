/* The FMI 2.0 boilerplate shared by the small C test FMUs (tests/cfmu/*.c): a model file defines
 * `Model` (plain values, copied whole as the FMU state), the MODEL_* hooks and the variable tables,
 * then includes this file. Every function of fmi2Functions.h is exported (section 2.1) unless
 * OMIT_<NAME> is defined (fmi2DeSerializeFMUstate: OMIT_DESERIALIZEFMUSTATE), to test an importer facing an FMU that lacks one. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;
typedef struct {
    fmi2Boolean newDiscreteStatesNeeded, terminateSimulation, nominalsOfContinuousStatesChanged,
        valuesOfContinuousStatesChanged, nextEventTimeDefined;
    fmi2Real nextEventTime;
} fmi2EventInfo;

#define EXPORT __attribute__((visibility("default")))

typedef struct {
    Model m;
    double time;
    double last_successful_time;
    fmi2CallbackFunctions cb;
    char name[64];
} Instance;

static void say(Instance *c, fmi2Status status, const char *message) {
    if (c->cb.logger) c->cb.logger(c->cb.componentEnvironment, c->name, status, "logAll", "%s", message);
}

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c; (void)on; (void)n; (void)cat;
    return fmi2OK;
}
EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                                     const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    (void)type; (void)guid; (void)res; (void)visible; (void)logging;
    Instance *c = calloc(1, sizeof(Instance));
    if (!c) return NULL;
    if (cb) c->cb = *cb;
    strncpy(c->name, name ? name : "", sizeof c->name - 1);
    MODEL_DEFAULTS(&c->m);
    return c;
}
EXPORT void fmi2FreeInstance(fmi2Component c) { free(c); }
EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol, fmi2Real t0,
                                      fmi2Boolean stop_defined, fmi2Real stop) {
    (void)tol_defined; (void)tol; (void)stop_defined; (void)stop;
    ((Instance *)c)->time = t0;
    ((Instance *)c)->last_successful_time = t0;
    return fmi2OK;
}
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    MODEL_INITIALIZE(&((Instance *)c)->m);
    return fmi2OK;
}
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    MODEL_DEFAULTS(&((Instance *)c)->m);
    return fmi2OK;
}

/* Values: each model lists its variables as pointers into Model by value reference. */
#define ACCESS(kind, type, table, n)                                                                   \
    EXPORT fmi2Status fmi2Get##kind(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, type v[]) { \
        Model *m = &((Instance *)c)->m;                                                               \
        MODEL_OUTPUTS(m);                                                                             \
        for (size_t i = 0; i < nvr; i++) {                                                            \
            if (vr[i] >= n) return fmi2Error;                                                         \
            v[i] = *table(m)[vr[i]];                                                                  \
        }                                                                                             \
        return fmi2OK;                                                                                \
    }                                                                                                 \
    EXPORT fmi2Status fmi2Set##kind(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const type v[]) { \
        Model *m = &((Instance *)c)->m;                                                               \
        for (size_t i = 0; i < nvr; i++) {                                                            \
            if (vr[i] >= n) return fmi2Error;                                                         \
            *table(m)[vr[i]] = v[i];                                                                  \
        }                                                                                             \
        return fmi2OK;                                                                                \
    }
ACCESS(Real, fmi2Real, REALS, N_REALS)
ACCESS(Integer, fmi2Integer, INTEGERS, N_INTEGERS)
ACCESS(Boolean, fmi2Boolean, BOOLEANS, N_BOOLEANS)
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)c; (void)vr; (void)v;
    return n == 0 ? fmi2OK : fmi2Error;
}
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)c; (void)vr; (void)v;
    return n == 0 ? fmi2OK : fmi2Error;
}

/* The FMU state: a copy of the instance's values. */
typedef struct { Model m; double time; } Snapshot;
EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    Instance *i = c;
    if (!*s) *s = malloc(sizeof(Snapshot));
    if (!*s) return fmi2Error;
    ((Snapshot *)*s)->m = i->m;
    ((Snapshot *)*s)->time = i->time;
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    Instance *i = c;
    if (!s) return fmi2Error;
    i->m = ((Snapshot *)s)->m;
    i->time = ((Snapshot *)s)->time;
    i->m.restored += 1;
    return fmi2OK;
}
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)c;
    free(*s);
    *s = NULL;
    return fmi2OK;
}
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) {
    (void)c; (void)s;
    *size = sizeof(Snapshot);
    return fmi2OK;
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size) {
    (void)c;
    if (size < sizeof(Snapshot)) return fmi2Error;
    memcpy(b, s, sizeof(Snapshot));
    return fmi2OK;
}
#ifndef OMIT_DESERIALIZEFMUSTATE
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *s) {
    (void)c;
    if (size < sizeof(Snapshot)) return fmi2Error;
    if (!*s) *s = malloc(sizeof(Snapshot));
    if (!*s) return fmi2Error;
    memcpy(*s, b, sizeof(Snapshot));
    return fmi2OK;
}
#endif
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                               const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    (void)c; (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return fmi2Error;
}

/* ModelExchange (section 3.2): x' = MODEL_DERIVATIVE, no events. */
EXPORT fmi2Status fmi2EnterEventMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *e) {
    (void)c;
    memset(e, 0, sizeof *e);
    return fmi2OK;
}
EXPORT fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean no_set, fmi2Boolean *enter, fmi2Boolean *term) {
    (void)c; (void)no_set;
    *enter = 0;
    *term = 0;
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { ((Instance *)c)->time = t; return fmi2OK; }
EXPORT fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t n) {
    Model *m = &((Instance *)c)->m;
    for (size_t i = 0; i < n && i < N_STATES; i++) *STATES(m)[i] = x[i];
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t n) {
    Model *m = &((Instance *)c)->m;
    for (size_t i = 0; i < n && i < N_STATES; i++) x[i] = *STATES(m)[i];
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t n) {
    Model *m = &((Instance *)c)->m;
    double d[N_STATES > 0 ? N_STATES : 1];
    MODEL_DERIVATIVES(m, d);
    for (size_t i = 0; i < n && i < N_STATES; i++) dx[i] = d[i];
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t n) { (void)c; (void)z; return n == 0 ? fmi2OK : fmi2Error; }
EXPORT fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t n) {
    (void)c;
    for (size_t i = 0; i < n; i++) x[i] = 1.0;
    return fmi2OK;
}

/* CoSimulation (section 4.2): MODEL_STEP advances over h, or refuses (fmi2Discard). */
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v;
    return fmi2Error;
}
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v;
    return fmi2Error;
}
EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_set_prior) {
    Instance *i = c;
    (void)no_set_prior;
    const char *why = MODEL_STEP(&i->m, t, h);
    if (why) {
        say(i, fmi2Discard, why);
        i->last_successful_time = t;
        return fmi2Discard;
    }
    i->time = t + h;
    i->last_successful_time = t + h;
    return fmi2OK;
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *v = ((Instance *)c)->last_successful_time;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    (void)c;
    if (s != fmi2Terminated) return fmi2Discard;
    *v = 0;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
