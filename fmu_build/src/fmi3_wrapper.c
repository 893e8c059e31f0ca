/*
 * FMI 3.0 co-simulation interface of the plant, over the same model core as the FMI 2.0
 * wrapper: its own state machine, arrays for the valves (Int8) and the detectors (Boolean),
 * FMU states and their serialization.  Functions this FMU does not support are defined
 * in the generated fmi3_stubs.c: they log and return fmi3Error.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "fmi3_variables.h"

typedef enum {
    Instantiated = 1 << 0,
    InitializationMode = 1 << 1,
    StepMode = 1 << 2,
    Terminated = 1 << 3,
    Error = 1 << 4
} State3;

#define ANY (Instantiated | InitializationMode | StepMode | Terminated | Error)
#define MASK_GET (InitializationMode | StepMode | Terminated | Error)
#define MASK_SET (Instantiated | InitializationMode | StepMode)
#define MAGIC3 0x4149524a45543033ULL /* "AIRJET03" */

typedef struct {
    unsigned long long magic;
    State3 state;
    fmi3LogMessageCallback logger;
    fmi3InstanceEnvironment env;
    int logging_on;
    char name[128];
    ModelData md;
} Instance3;

typedef struct {
    unsigned long long magic;
    State3 state;
    ModelData md;
} Snapshot3;

typedef struct {
    char format[16];
    char model[32];
    char token[48];
    unsigned long long size;
} Header3;

#define SERIAL3_SIZE (sizeof(Header3) + sizeof(Snapshot3) + sizeof(unsigned long long))

static void log3(Instance3 *c, fmi3Status status, const char *category, const char *fmt, ...) {
    if (!c || !c->logger) return;
    if (status == fmi3OK && !c->logging_on) return;
    char buf[AIRJET_MSG_LEN + 128];
    va_list args;
    va_start(args, fmt);
    vsnprintf(buf, sizeof(buf), fmt, args);
    va_end(args);
    c->logger(c->env, status, category, buf);
}

#define ERR(c, ...) log3((c), fmi3Error, "logStatusError", __VA_ARGS__)

static Instance3 *inst(fmi3Instance instance) {
    Instance3 *c = (Instance3 *)instance;
    return c && c->magic == MAGIC3 ? c : NULL;
}

static fmi3Status fail3(Instance3 *c) {
    c->state = Error;
    return fmi3Error;
}

#define BEGIN3(function, mask)                                                                 \
    Instance3 *c = inst(instance);                                                             \
    if (!c) return fmi3Error;                                                                  \
    if (!(c->state & (mask))) {                                                                \
        ERR(c, "%s must not be called in the current state (%d).", function, (int)c->state);   \
        return fmi3Error;                                                                      \
    }

fmi3Status airjet3_unsupported(fmi3Instance instance, const char *function) {
    Instance3 *c = inst(instance);
    if (c) ERR(c, "%s is not supported by this co-simulation FMU.", function);
    return fmi3Error;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    BEGIN3("fmi3SetDebugLogging", ANY);
    (void)nCategories, (void)categories;
    c->logging_on = loggingOn ? 1 : 0;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                               "fmi3InstantiateModelExchange: this FMU supports co-simulation only.");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                               "fmi3InstantiateScheduledExecution: this FMU supports co-simulation only.");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath, (void)visible, (void)earlyReturnAllowed, (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables, (void)intermediateUpdate;
#define INST3_ERROR(msg)                                                                       \
    do {                                                                                       \
        if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", msg);     \
        return NULL;                                                                           \
    } while (0)
    if (!instanceName || !instanceName[0]) INST3_ERROR("fmi3InstantiateCoSimulation: missing instance name.");
    if (!instantiationToken || strcmp(instantiationToken, AIRJET_GUID) != 0)
        INST3_ERROR("fmi3InstantiateCoSimulation: the instantiation token does not match this FMU's.");
    if (eventModeUsed) INST3_ERROR("fmi3InstantiateCoSimulation: event mode is not supported (hasEventMode=false).");
    Instance3 *c = (Instance3 *)calloc(1, sizeof(Instance3));
    if (!c) INST3_ERROR("fmi3InstantiateCoSimulation: out of memory.");
#undef INST3_ERROR
    c->magic = MAGIC3;
    c->logger = logMessage;
    c->env = instanceEnvironment;
    c->logging_on = loggingOn ? 1 : 0;
    snprintf(c->name, sizeof(c->name), "%s", instanceName);
    airjet_set_defaults(&c->md);
    c->state = Instantiated;
    return c;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance3 *c = inst(instance);
    if (!c) return;
    c->magic = 0;
    free(c);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    BEGIN3("fmi3EnterInitializationMode", Instantiated);
    (void)stopTimeDefined, (void)stopTime;
    if ((toleranceDefined && !(tolerance > 0 && tolerance < 1)) || !isfinite(startTime)) {
        ERR(c, "fmi3EnterInitializationMode: tolerance = %g must be in (0, 1) and startTime = %g finite.", tolerance,
            startTime);
        return fail3(c);
    }
    c->md.time = startTime;
    c->md.rtol_used = toleranceDefined ? tolerance : c->md.rtol;
    c->state = InitializationMode;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    BEGIN3("fmi3ExitInitializationMode", InitializationMode);
    char msg[AIRJET_MSG_LEN];
    const double t0 = c->md.time, rtol = c->md.rtol_used;
    if (airjet_initialize(&c->md, t0, msg, sizeof(msg))) {
        ERR(c, "fmi3ExitInitializationMode: %s.", msg);
        return fail3(c);
    }
    c->md.rtol_used = rtol;
    c->state = StepMode;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    BEGIN3("fmi3Terminate", StepMode);
    c->state = Terminated;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    BEGIN3("fmi3Reset", ANY);
    airjet_set_defaults(&c->md);
    c->state = Instantiated;
    return fmi3OK;
}

/* --- values --------------------------------------------------------------------------- */

static const Variable3Info *var3(Instance3 *c, const char *function, fmi3ValueReference vr, Variable3Type type) {
    if (vr >= AIRJET_N_VARIABLES3 || AIRJET_VARIABLES3[vr].type != type) {
        ERR(c, "%s: unknown value reference %u for this type.", function, vr);
        return NULL;
    }
    return &AIRJET_VARIABLES3[vr];
}

static size_t n_elems(const Variable3Info *v) { return v->count ? v->count : 1; }

/* Total number of values the references address, or (size_t)-1 on a bad reference. */
static size_t count_values(Instance3 *c, const char *function, const fmi3ValueReference vr[], size_t nvr,
                           Variable3Type type) {
    size_t n = 0;
    for (size_t i = 0; i < nvr; i++) {
        const Variable3Info *v = var3(c, function, vr[i], type);
        if (!v) return (size_t)-1;
        n += n_elems(v);
    }
    return n;
}

/* The arrays are there and the references address exactly nValues values of this type. */
static int arguments_ok(Instance3 *c, const char *function, const fmi3ValueReference vr[], size_t nvr,
                        const void *values, size_t nValues, Variable3Type type) {
    if (nvr > 0 && (!vr || !values)) {
        ERR(c, "%s: NULL arrays.", function);
        return 0;
    }
    size_t n = count_values(c, function, vr, nvr, type);
    if (n == (size_t)-1) return 0;
    if (n != nValues) {
        ERR(c, "%s: nValues = %zu, the value references address %zu values.", function, nValues, n);
        return 0;
    }
    return 1;
}

static fmi3Status get_values(Instance3 *c, const char *function, const fmi3ValueReference vr[], size_t nvr,
                             void *values, size_t nValues, Variable3Type type) {
    if (!arguments_ok(c, function, vr, nvr, values, nValues, type)) return fail3(c);
    if (!c->md.outputs_valid && (c->state & (StepMode | Terminated | Error))) airjet_update_outputs(&c->md);
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        const Variable3Info *v = &AIRJET_VARIABLES3[vr[i]];
        for (size_t e = 0; e < n_elems(v); e++, k++) {
            if (v->first < 0) { /* time */
                ((fmi3Float64 *)values)[k] = c->md.time;
                continue;
            }
            unsigned vr2 = (unsigned)v->first + (unsigned)e;
            switch (type) {
            case AIRJET3_FLOAT64: ((fmi3Float64 *)values)[k] = *airjet_real_ref(&c->md, vr2); break;
            case AIRJET3_INT32: ((fmi3Int32 *)values)[k] = *airjet_int_ref(&c->md, vr2); break;
            case AIRJET3_INT8: ((fmi3Int8 *)values)[k] = (fmi3Int8)*airjet_int_ref(&c->md, vr2); break;
            case AIRJET3_BOOLEAN: ((fmi3Boolean *)values)[k] = *airjet_int_ref(&c->md, vr2) != 0; break;
            }
        }
    }
    return fmi3OK;
}

static double value_at(const void *values, size_t k, Variable3Type type) {
    switch (type) {
    case AIRJET3_FLOAT64: return ((const fmi3Float64 *)values)[k];
    case AIRJET3_INT32: return ((const fmi3Int32 *)values)[k];
    case AIRJET3_INT8: return ((const fmi3Int8 *)values)[k];
    default: return ((const fmi3Boolean *)values)[k] ? 1.0 : 0.0;
    }
}

/* Check every value first, then store them all: a rejected call changes nothing. */
static fmi3Status set_values(Instance3 *c, const char *function, const fmi3ValueReference vr[], size_t nvr,
                             const void *values, size_t nValues, Variable3Type type) {
    if (!arguments_ok(c, function, vr, nvr, values, nValues, type)) return fail3(c);
    char msg[AIRJET_MSG_LEN];
    for (int pass = 0; pass < 2; pass++) {
        size_t k = 0;
        for (size_t i = 0; i < nvr; i++) {
            const Variable3Info *v = &AIRJET_VARIABLES3[vr[i]];
            if (pass == 0) {
                if (v->causality == AIRJET_OUTPUT || v->causality == AIRJET_INDEPENDENT ||
                    (v->causality == AIRJET_PARAMETER && c->state == StepMode)) {
                    ERR(c, "%s: %s (value reference %u) cannot be set now.", function, v->name, vr[i]);
                    return fail3(c);
                }
            }
            for (size_t e = 0; e < n_elems(v); e++, k++) {
                unsigned vr2 = (unsigned)v->first + (unsigned)e;
                double x = value_at(values, k, type);
                if (pass == 0) {
                    if (airjet_check_value(vr2, x, msg, sizeof(msg))) {
                        ERR(c, "%s: %s (value reference %u).", function, msg, vr[i]);
                        return fail3(c);
                    }
                } else if (type == AIRJET3_FLOAT64) {
                    *airjet_real_ref(&c->md, vr2) = x;
                } else {
                    *airjet_int_ref(&c->md, vr2) = (int)x;
                }
            }
        }
    }
    c->md.outputs_valid = 0;
    if (c->state != StepMode) {
        airjet_update_derived(&c->md);
        airjet_set_initial_state(&c->md);
    }
    return fmi3OK;
}

#define GETTER(NAME, CTYPE, TYPE)                                                              \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, CTYPE values[], \
                    size_t nValues) {                                                          \
        BEGIN3(#NAME, MASK_GET);                                                               \
        return get_values(c, #NAME, vr, nvr, values, nValues, TYPE);                           \
    }
#define SETTER(NAME, CTYPE, TYPE)                                                              \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,          \
                    const CTYPE values[], size_t nValues) {                                    \
        BEGIN3(#NAME, MASK_SET);                                                               \
        return set_values(c, #NAME, vr, nvr, values, nValues, TYPE);                           \
    }

GETTER(fmi3GetFloat64, fmi3Float64, AIRJET3_FLOAT64)
GETTER(fmi3GetInt32, fmi3Int32, AIRJET3_INT32)
GETTER(fmi3GetInt8, fmi3Int8, AIRJET3_INT8)
GETTER(fmi3GetBoolean, fmi3Boolean, AIRJET3_BOOLEAN)
SETTER(fmi3SetFloat64, fmi3Float64, AIRJET3_FLOAT64)
SETTER(fmi3SetInt32, fmi3Int32, AIRJET3_INT32)
SETTER(fmi3SetInt8, fmi3Int8, AIRJET3_INT8)
SETTER(fmi3SetBoolean, fmi3Boolean, AIRJET3_BOOLEAN)

/* --- FMU states ---------------------------------------------------------------------- */

static Snapshot3 *snap3(fmi3FMUState s) {
    Snapshot3 *p = (Snapshot3 *)s;
    return p && p->magic == MAGIC3 ? p : NULL;
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    BEGIN3("fmi3GetFMUState", ANY);
    if (!FMUState) {
        ERR(c, "fmi3GetFMUState: FMUState is NULL.");
        return fail3(c);
    }
    Snapshot3 *s = snap3(*FMUState);
    if (!s && !(s = (Snapshot3 *)calloc(1, sizeof(Snapshot3)))) {
        ERR(c, "fmi3GetFMUState: out of memory.");
        return fail3(c);
    }
    s->magic = MAGIC3;
    s->state = c->state;
    s->md = c->md;
    *FMUState = s;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    BEGIN3("fmi3SetFMUState", ANY);
    Snapshot3 *s = snap3(FMUState);
    if (!s) {
        ERR(c, "fmi3SetFMUState: not a state of this FMU.");
        return fail3(c);
    }
    c->state = s->state;
    c->md = s->md;
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    BEGIN3("fmi3FreeFMUState", ANY);
    if (!FMUState || !*FMUState) return fmi3OK;
    Snapshot3 *s = snap3(*FMUState);
    if (!s) {
        ERR(c, "fmi3FreeFMUState: not a state of this FMU.");
        return fail3(c);
    }
    s->magic = 0;
    free(s);
    *FMUState = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    BEGIN3("fmi3SerializedFMUStateSize", ANY);
    if (!snap3(FMUState) || !size) {
        ERR(c, "fmi3SerializedFMUStateSize: invalid FMUState or size.");
        return fail3(c);
    }
    *size = SERIAL3_SIZE;
    return fmi3OK;
}

static void header3(Header3 *h) {
    memset(h, 0, sizeof(*h));
    snprintf(h->format, sizeof(h->format), "AirJetState3/1");
    snprintf(h->model, sizeof(h->model), "%s", AIRJET_MODEL_IDENTIFIER);
    snprintf(h->token, sizeof(h->token), "%s", AIRJET_GUID);
    h->size = sizeof(Snapshot3);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    BEGIN3("fmi3SerializeFMUState", ANY);
    Snapshot3 *s = snap3(FMUState);
    if (!s || !serializedState || size < SERIAL3_SIZE) {
        ERR(c, "fmi3SerializeFMUState: invalid FMUState, buffer or size %zu.", size);
        return fail3(c);
    }
    Header3 h;
    header3(&h);
    memcpy(serializedState, &h, sizeof(h));
    memcpy(serializedState + sizeof(h), s, sizeof(*s));
    unsigned long long sum = airjet_checksum(serializedState, sizeof(h) + sizeof(*s));
    memcpy(serializedState + sizeof(h) + sizeof(*s), &sum, sizeof(sum));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    BEGIN3("fmi3DeserializeFMUState", ANY);
    Header3 expected, h;
    header3(&expected);
    if (!serializedState || !FMUState || size != SERIAL3_SIZE) {
        ERR(c, "fmi3DeserializeFMUState: %zu bytes given, a state of %s has %zu.", size, AIRJET_MODEL_IDENTIFIER,
            (size_t)SERIAL3_SIZE);
        return fail3(c);
    }
    memcpy(&h, serializedState, sizeof(h));
    unsigned long long sum;
    memcpy(&sum, serializedState + sizeof(h) + sizeof(Snapshot3), sizeof(sum));
    if (memcmp(&h, &expected, sizeof(h)) != 0 || sum != airjet_checksum(serializedState, sizeof(h) + sizeof(Snapshot3))) {
        ERR(c, "fmi3DeserializeFMUState: not an intact serialized state of %s.", AIRJET_MODEL_IDENTIFIER);
        return fail3(c);
    }
    Snapshot3 tmp;
    memcpy(&tmp, serializedState + sizeof(h), sizeof(tmp));
    char msg[AIRJET_MSG_LEN];
    const State3 ok = Instantiated | InitializationMode | StepMode | Terminated;
    if (tmp.magic != MAGIC3 || !(tmp.state & ok) || (tmp.state & (tmp.state - 1)) ||
        airjet_check_state(&tmp.md, msg, sizeof(msg))) {
        ERR(c, "fmi3DeserializeFMUState: invalid contents.");
        return fail3(c);
    }
    airjet_update_derived(&tmp.md);
    Snapshot3 *s = snap3(*FMUState);
    if (!s && !(s = (Snapshot3 *)calloc(1, sizeof(Snapshot3)))) {
        ERR(c, "fmi3DeserializeFMUState: out of memory.");
        return fail3(c);
    }
    *s = tmp;
    *FMUState = s;
    return fmi3OK;
}

/* --- stepping ------------------------------------------------------------------------- */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    BEGIN3("fmi3DoStep", StepMode);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!(communicationStepSize > 0) || !isfinite(communicationStepSize)) {
        ERR(c, "fmi3DoStep: communicationStepSize = %g must be a finite number > 0.", communicationStepSize);
        return fail3(c);
    }
    const double t = c->md.time;
    if (!(fabs(currentCommunicationPoint - t) <= 1e-9 * fmax(1.0, fabs(t)))) {
        ERR(c, "fmi3DoStep: currentCommunicationPoint = %.17g s is not the FMU's time %.17g s.",
            currentCommunicationPoint, t);
        return fail3(c);
    }
    char msg[AIRJET_MSG_LEN];
    if (airjet_advance(&c->md, currentCommunicationPoint + communicationStepSize, msg, sizeof(msg))) {
        ERR(c, "fmi3DoStep: %s.", msg);
        return fail3(c);
    }
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = c->md.time;
    return fmi3OK;
}
