/*
 * FMI 2.0 co-simulation interface of the plant: the calling-sequence state
 * machine, argument checks, logging, FMU states and their serialization.
 * The physics lives in model.c, thrust.c, failures.c and dynamics.c; this
 * file never computes any of it.
 *
 * Nothing here aborts: every entry point checks its arguments and the state
 * it is called in, logs what is wrong through the importer's logger and
 * returns a status.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"

/* States of the FMI 2.0 co-simulation state machine (standard, section 4.2.4). */
typedef enum {
    StartAndEnd = 1 << 0,
    Instantiated = 1 << 1,
    InitializationMode = 1 << 2,
    StepComplete = 1 << 3,
    StepInProgress = 1 << 4,
    StepFailed = 1 << 5,
    StepCanceled = 1 << 6,
    Terminated = 1 << 7,
    Error = 1 << 8,
    Fatal = 1 << 9
} ModelState;

/* The states in which each function may be called. */
#define MASK_SetDebugLogging                                                                   \
    (Instantiated | InitializationMode | StepComplete | StepInProgress | StepFailed |         \
     StepCanceled | Terminated | Error)
#define MASK_FreeInstance                                                                      \
    (Instantiated | InitializationMode | StepComplete | StepFailed | StepCanceled |           \
     Terminated | Error)
#define MASK_SetupExperiment Instantiated
#define MASK_EnterInitializationMode Instantiated
#define MASK_ExitInitializationMode InitializationMode
#define MASK_Terminate (StepComplete | StepFailed)
#define MASK_Reset MASK_FreeInstance
#define MASK_Get (InitializationMode | StepComplete | StepFailed | StepCanceled | Terminated | Error)
#define MASK_Set (Instantiated | InitializationMode | StepComplete)
#define MASK_FMUstate MASK_FreeInstance
#define MASK_GetDirectionalDerivative MASK_Get
#define MASK_SetRealInputDerivatives (Instantiated | InitializationMode | StepComplete)
#define MASK_GetRealOutputDerivatives (StepComplete | StepFailed | StepCanceled | Terminated | Error)
#define MASK_DoStep StepComplete
#define MASK_CancelStep StepInProgress
#define MASK_GetStatus (StepComplete | StepInProgress | StepFailed | Terminated)

/* Log categories, in the order of modelDescription.xml. */
enum { LOG_EVENTS, LOG_STATUS_WARNING, LOG_STATUS_ERROR, LOG_INTEGRATOR, LOG_ALL, N_LOG_CATEGORIES };
static const char *LOG_CATEGORY_NAMES[N_LOG_CATEGORIES] = {
    "logEvents", "logStatusWarning", "logStatusError", "logIntegrator", "logAll"};

#define MAGIC 0x4149524a45543031ULL /* "AIRJET01" */

typedef struct {
    unsigned long long magic; /* MAGIC while the instance is alive, 0 once freed */
    ModelState state;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    char name[128];
    int logging_on;
    int category_on[N_LOG_CATEGORIES];
    double start_time;
    int tolerance_defined;
    double tolerance;
    ModelData md;
} Instance;

/* What an FMU state holds: the model data and the state machine's state. */
typedef struct {
    unsigned long long magic;
    ModelState state;
    double start_time;
    ModelData md;
} Snapshot;

/* Serialized form: header, snapshot bytes, checksum of both. */
typedef struct {
    char format[16];     /* "AirJetState/1" */
    char model[32];      /* model identifier */
    char guid[48];       /* instantiation token */
    unsigned long long size;
} SerialHeader;

#define SERIAL_FORMAT "AirJetState/1"
#define SERIAL_SIZE (sizeof(SerialHeader) + sizeof(Snapshot) + sizeof(unsigned long long))

static void log_message(Instance *c, fmi2Status status, int category, const char *fmt, ...) {
    if (!c || !c->logger) return;
    if (category != LOG_STATUS_ERROR && !c->logging_on) return;
    if (!c->category_on[category] && !c->category_on[LOG_ALL]) return;
    char buf[AIRJET_MSG_LEN + 128];
    va_list args;
    va_start(args, fmt);
    vsnprintf(buf, sizeof(buf), fmt, args);
    va_end(args);
    c->logger(c->env, c->name, status, LOG_CATEGORY_NAMES[category], "%s", buf);
}

#define LOG_ERROR(c, ...) log_message((c), fmi2Error, LOG_STATUS_ERROR, __VA_ARGS__)

/* The instance behind a handle, or NULL for a handle that is not one of ours. */
static Instance *instance_of(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c || c->magic != MAGIC) return NULL;
    return c;
}

static int allowed(Instance *c, const char *function, int mask) {
    if (!c) return 0;
    if (c->state & mask) return 1;
    LOG_ERROR(c, "%s must not be called in the current state (%d).", function, (int)c->state);
    return 0;
}

/* Every fmi2Error moves the instance to the Error state (standard, 2.1.3). */
static fmi2Status fail(Instance *c) {
    c->state = Error;
    return fmi2Error;
}

#define BEGIN(function, mask)                                                                  \
    Instance *c = instance_of(comp);                                                           \
    if (!c) return fmi2Error;                                                                  \
    if (!allowed(c, function, mask)) return fmi2Error

/* --- inquiry, logging, life cycle ----------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    BEGIN("fmi2SetDebugLogging", MASK_SetDebugLogging);
    if (nCategories > 0 && !categories) {
        LOG_ERROR(c, "fmi2SetDebugLogging: categories is NULL but nCategories = %zu.", nCategories);
        return fmi2Error;
    }
    c->logging_on = loggingOn ? 1 : 0;
    for (int k = 0; k < N_LOG_CATEGORIES; k++) c->category_on[k] = nCategories == 0 ? 1 : 0;
    c->category_on[LOG_STATUS_ERROR] = 1;
    for (size_t i = 0; i < nCategories; i++) {
        int found = 0;
        for (int k = 0; k < N_LOG_CATEGORIES; k++) {
            if (categories[i] && strcmp(categories[i], LOG_CATEGORY_NAMES[k]) == 0) {
                c->category_on[k] = 1;
                found = 1;
            }
        }
        if (!found) {
            LOG_ERROR(c, "fmi2SetDebugLogging: unknown log category \"%s\".",
                      categories[i] ? categories[i] : "(null)");
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;
    (void)visible;
    fmi2CallbackLogger logger = functions ? functions->logger : NULL;
    fmi2ComponentEnvironment env = functions ? functions->componentEnvironment : NULL;
    const char *name = instanceName ? instanceName : "?";
#define INSTANTIATE_ERROR(...)                                                                 \
    do {                                                                                       \
        if (logger) logger(env, name, fmi2Error, "logStatusError", __VA_ARGS__);                \
        return NULL;                                                                           \
    } while (0)
    if (!instanceName || !instanceName[0]) INSTANTIATE_ERROR("fmi2Instantiate: missing instance name.");
    if (fmuType != fmi2CoSimulation)
        INSTANTIATE_ERROR("fmi2Instantiate: %s supports co-simulation only (fmuType = %d).",
                          AIRJET_MODEL_IDENTIFIER, (int)fmuType);
    if (!fmuGUID || strcmp(fmuGUID, AIRJET_GUID) != 0)
        INSTANTIATE_ERROR("fmi2Instantiate: GUID \"%s\" does not match this FMU's \"%s\".",
                          fmuGUID ? fmuGUID : "(null)", AIRJET_GUID);
    Instance *c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) INSTANTIATE_ERROR("fmi2Instantiate: out of memory.");
#undef INSTANTIATE_ERROR
    c->magic = MAGIC;
    c->logger = logger;
    c->env = env;
    snprintf(c->name, sizeof(c->name), "%s", instanceName);
    c->logging_on = loggingOn ? 1 : 0;
    for (int k = 0; k < N_LOG_CATEGORIES; k++) c->category_on[k] = 1;
    airjet_set_defaults(&c->md);
    c->state = Instantiated;
    log_message(c, fmi2OK, LOG_EVENTS, "instantiated %s (%d nozzles, %d detectors)",
                AIRJET_MODEL_IDENTIFIER, AIRJET_N_NOZZLES, AIRJET_N_DETECTORS);
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = instance_of(comp);
    if (!c || !allowed(c, "fmi2FreeInstance", MASK_FreeInstance)) return;
    c->magic = 0;
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    BEGIN("fmi2SetupExperiment", MASK_SetupExperiment);
    if (toleranceDefined && !(tolerance > 0 && tolerance < 1)) {
        LOG_ERROR(c, "fmi2SetupExperiment: tolerance = %g must be in (0, 1).", tolerance);
        return fail(c);
    }
    if (!isfinite(startTime)) {
        LOG_ERROR(c, "fmi2SetupExperiment: startTime = %g is not finite.", startTime);
        return fail(c);
    }
    if (stopTimeDefined && !(stopTime >= startTime)) {
        LOG_ERROR(c, "fmi2SetupExperiment: stopTime = %g is before startTime = %g.", stopTime,
                  startTime);
        return fail(c);
    }
    c->tolerance_defined = toleranceDefined ? 1 : 0;
    c->tolerance = tolerance;
    c->start_time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    BEGIN("fmi2EnterInitializationMode", MASK_EnterInitializationMode);
    c->state = InitializationMode;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    BEGIN("fmi2ExitInitializationMode", MASK_ExitInitializationMode);
    char msg[AIRJET_MSG_LEN];
    if (airjet_initialize(&c->md, c->start_time, msg, sizeof(msg))) {
        LOG_ERROR(c, "fmi2ExitInitializationMode: %s.", msg);
        return fail(c);
    }
    c->md.rtol_used = c->tolerance_defined ? c->tolerance : c->md.rtol;
    c->state = StepComplete;
    log_message(c, fmi2OK, LOG_EVENTS,
                "initialized at t = %g s: (x, y, theta) = (%g mm, %g mm, %g rad), rtol = %g, "
                "atol = %g",
                c->md.time, 1e3 * c->md.s[0], 1e3 * c->md.s[1], c->md.s[2], c->md.rtol_used,
                c->md.atol);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    BEGIN("fmi2Terminate", MASK_Terminate);
    c->state = Terminated;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    BEGIN("fmi2Reset", MASK_Reset);
    airjet_set_defaults(&c->md);
    c->start_time = 0;
    c->tolerance_defined = 0;
    c->state = Instantiated;
    return fmi2OK;
}

/* --- getting and setting values ------------------------------------------ */

static int check_arrays(Instance *c, const char *function, const fmi2ValueReference vr[],
                        size_t nvr, const void *value) {
    if (nvr > 0 && (!vr || !value)) {
        LOG_ERROR(c, "%s: vr or value is NULL but nvr = %zu.", function, nvr);
        return 0;
    }
    return 1;
}

static int known(Instance *c, const char *function, fmi2ValueReference vr, VariableType type) {
    if (vr >= (fmi2ValueReference)AIRJET_N_VARIABLES || AIRJET_VARIABLES[vr].type != type) {
        static const char *type_names[] = {"Real", "Integer", "Boolean"};
        LOG_ERROR(c, "%s: unknown %s value reference %u.", function, type_names[type], vr);
        return 0;
    }
    return 1;
}

static void ensure_outputs(Instance *c) {
    if (!c->md.outputs_valid && (c->state & MASK_Get))
        airjet_update_outputs(&c->md);
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    BEGIN("fmi2GetReal", MASK_Get);
    if (!check_arrays(c, "fmi2GetReal", vr, nvr, value)) return fail(c);
    ensure_outputs(c);
    for (size_t i = 0; i < nvr; i++) {
        if (!known(c, "fmi2GetReal", vr[i], AIRJET_REAL)) return fail(c);
        value[i] = *airjet_real_ref(&c->md, vr[i]);
    }
    return fmi2OK;
}

static fmi2Status get_int(Instance *c, const char *function, VariableType type,
                          const fmi2ValueReference vr[], size_t nvr, int value[]) {
    if (!check_arrays(c, function, vr, nvr, value)) return fail(c);
    ensure_outputs(c);
    for (size_t i = 0; i < nvr; i++) {
        if (!known(c, function, vr[i], type)) return fail(c);
        value[i] = *airjet_int_ref(&c->md, vr[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    BEGIN("fmi2GetInteger", MASK_Get);
    return get_int(c, "fmi2GetInteger", AIRJET_INTEGER, vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    BEGIN("fmi2GetBoolean", MASK_Get);
    return get_int(c, "fmi2GetBoolean", AIRJET_BOOLEAN, vr, nvr, value);
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    BEGIN("fmi2GetString", MASK_Get);
    (void)value;
    if (nvr > 0) {
        LOG_ERROR(c, "fmi2GetString: this FMU has no String variable (value reference %u).",
                  vr ? vr[0] : 0u);
        return fail(c);
    }
    return fmi2OK;
}

/* May variable vr be set in the instance's current state? */
static int settable(Instance *c, const char *function, fmi2ValueReference vr) {
    const VariableInfo *v = &AIRJET_VARIABLES[vr];
    if (v->causality == AIRJET_OUTPUT) {
        LOG_ERROR(c, "%s: %s (value reference %u) is an output and cannot be set.", function,
                  v->name, vr);
        return 0;
    }
    if (v->causality == AIRJET_PARAMETER && c->state == StepComplete) {
        LOG_ERROR(c, "%s: %s (value reference %u) is a fixed parameter and cannot be set after "
                     "initialization.", function, v->name, vr);
        return 0;
    }
    return 1;
}

/* Check every value first, then store them all: a rejected call changes nothing. */
#define SET_VALUES(function, TYPE, REF)                                                       \
    do {                                                                                       \
        if (!check_arrays(c, function, vr, nvr, value)) return fail(c);                        \
        char msg[AIRJET_MSG_LEN];                                                              \
        for (size_t i = 0; i < nvr; i++) {                                                     \
            if (!known(c, function, vr[i], TYPE) || !settable(c, function, vr[i]))             \
                return fail(c);                                                                \
            if (airjet_check_value(vr[i], (double)value[i], msg, sizeof(msg))) {               \
                LOG_ERROR(c, "%s: %s (value reference %u).", function, msg, vr[i]);            \
                return fail(c);                                                                \
            }                                                                                  \
        }                                                                                      \
        for (size_t i = 0; i < nvr; i++) *REF(&c->md, vr[i]) = value[i];                       \
        c->md.outputs_valid = 0;                                                               \
        if (c->state != StepComplete) {                                                        \
            airjet_update_derived(&c->md);                                                     \
            airjet_set_initial_state(&c->md);                                                  \
        }                                                                                      \
    } while (0)

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    BEGIN("fmi2SetReal", MASK_Set);
    SET_VALUES("fmi2SetReal", AIRJET_REAL, airjet_real_ref);
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    BEGIN("fmi2SetInteger", MASK_Set);
    SET_VALUES("fmi2SetInteger", AIRJET_INTEGER, airjet_int_ref);
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    BEGIN("fmi2SetBoolean", MASK_Set);
    if (!check_arrays(c, "fmi2SetBoolean", vr, nvr, value)) return fail(c);
    /* any non-zero fmi2Boolean means true */
    for (size_t i = 0; i < nvr; i++) {
        if (!known(c, "fmi2SetBoolean", vr[i], AIRJET_BOOLEAN) ||
            !settable(c, "fmi2SetBoolean", vr[i]))
            return fail(c);
    }
    for (size_t i = 0; i < nvr; i++) *airjet_int_ref(&c->md, vr[i]) = value[i] ? 1 : 0;
    if (c->state != StepComplete) airjet_set_initial_state(&c->md);
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    BEGIN("fmi2SetString", MASK_Set);
    (void)value;
    if (nvr > 0) {
        LOG_ERROR(c, "fmi2SetString: this FMU has no String variable (value reference %u).",
                  vr ? vr[0] : 0u);
        return fail(c);
    }
    return fmi2OK;
}

/* --- FMU states ------------------------------------------------------------ */

static Snapshot *snapshot_of(fmi2FMUstate state) {
    Snapshot *s = (Snapshot *)state;
    if (!s || s->magic != MAGIC) return NULL;
    return s;
}

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    BEGIN("fmi2GetFMUstate", MASK_FMUstate);
    if (!FMUstate) {
        LOG_ERROR(c, "fmi2GetFMUstate: FMUstate is NULL.");
        return fail(c);
    }
    Snapshot *s = snapshot_of(*FMUstate);
    if (!s) {
        s = (Snapshot *)calloc(1, sizeof(Snapshot));
        if (!s) {
            LOG_ERROR(c, "fmi2GetFMUstate: out of memory.");
            return fail(c);
        }
    }
    s->magic = MAGIC;
    s->state = c->state;
    s->start_time = c->start_time;
    s->md = c->md;
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate) {
    BEGIN("fmi2SetFMUstate", MASK_FMUstate);
    Snapshot *s = snapshot_of(FMUstate);
    if (!s) {
        LOG_ERROR(c, "fmi2SetFMUstate: FMUstate is not a state of this FMU.");
        return fail(c);
    }
    c->state = s->state;
    c->start_time = s->start_time;
    c->md = s->md;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    BEGIN("fmi2FreeFMUstate", MASK_FMUstate);
    if (!FMUstate || !*FMUstate) return fmi2OK; /* nothing to free */
    Snapshot *s = snapshot_of(*FMUstate);
    if (!s) {
        LOG_ERROR(c, "fmi2FreeFMUstate: FMUstate is not a state of this FMU.");
        return fail(c);
    }
    s->magic = 0;
    free(s);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size) {
    BEGIN("fmi2SerializedFMUstateSize", MASK_FMUstate);
    if (!snapshot_of(FMUstate) || !size) {
        LOG_ERROR(c, "fmi2SerializedFMUstateSize: invalid FMUstate or size pointer.");
        return fail(c);
    }
    *size = SERIAL_SIZE;
    return fmi2OK;
}

static void make_header(SerialHeader *h) {
    memset(h, 0, sizeof(*h));
    snprintf(h->format, sizeof(h->format), "%s", SERIAL_FORMAT);
    snprintf(h->model, sizeof(h->model), "%s", AIRJET_MODEL_IDENTIFIER);
    snprintf(h->guid, sizeof(h->guid), "%s", AIRJET_GUID);
    h->size = sizeof(Snapshot);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    BEGIN("fmi2SerializeFMUstate", MASK_FMUstate);
    Snapshot *s = snapshot_of(FMUstate);
    if (!s || !serializedState || size < SERIAL_SIZE) {
        LOG_ERROR(c, "fmi2SerializeFMUstate: invalid FMUstate, buffer or size %zu (need %zu).",
                  size, (size_t)SERIAL_SIZE);
        return fail(c);
    }
    SerialHeader h;
    make_header(&h);
    unsigned char *p = (unsigned char *)serializedState;
    memcpy(p, &h, sizeof(h));
    memcpy(p + sizeof(h), s, sizeof(*s));
    unsigned long long sum = airjet_checksum(p, sizeof(h) + sizeof(*s));
    memcpy(p + sizeof(h) + sizeof(*s), &sum, sizeof(sum));
    return fmi2OK;
}

/* Check a deserialized snapshot's contents as strictly as set calls would. */
static int valid_snapshot(const Snapshot *s, char *msg, size_t len) {
    if (airjet_check_state(&s->md, msg, len)) return 0;
    const ModelState ok_states =
        Instantiated | InitializationMode | StepComplete | StepFailed | StepCanceled | Terminated;
    if (!(s->state & ok_states) || (s->state & (s->state - 1))) {
        snprintf(msg, len, "invalid state machine state %d", (int)s->state);
        return 0;
    }
    if (!isfinite(s->start_time)) {
        snprintf(msg, len, "invalid start time");
        return 0;
    }
    return 1;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    BEGIN("fmi2DeSerializeFMUstate", MASK_FMUstate);
    if (!serializedState || !FMUstate) {
        LOG_ERROR(c, "fmi2DeSerializeFMUstate: serializedState or FMUstate is NULL.");
        return fail(c);
    }
    if (size != SERIAL_SIZE) {
        LOG_ERROR(c, "fmi2DeSerializeFMUstate: %zu bytes given, a state of %s has %zu.", size,
                  AIRJET_MODEL_IDENTIFIER, (size_t)SERIAL_SIZE);
        return fail(c);
    }
    const unsigned char *p = (const unsigned char *)serializedState;
    SerialHeader expected, h;
    make_header(&expected);
    memcpy(&h, p, sizeof(h));
    if (memcmp(&h, &expected, sizeof(h)) != 0) {
        LOG_ERROR(c, "fmi2DeSerializeFMUstate: not a serialized state of %s with GUID %s.",
                  AIRJET_MODEL_IDENTIFIER, AIRJET_GUID);
        return fail(c);
    }
    unsigned long long sum;
    memcpy(&sum, p + sizeof(h) + sizeof(Snapshot), sizeof(sum));
    if (sum != airjet_checksum(p, sizeof(h) + sizeof(Snapshot))) {
        LOG_ERROR(c, "fmi2DeSerializeFMUstate: checksum mismatch, the state is corrupted.");
        return fail(c);
    }
    Snapshot tmp;
    memcpy(&tmp, p + sizeof(h), sizeof(tmp));
    char msg[AIRJET_MSG_LEN];
    if (tmp.magic != MAGIC || !valid_snapshot(&tmp, msg, sizeof(msg))) {
        LOG_ERROR(c, "fmi2DeSerializeFMUstate: invalid contents: %s.",
                  tmp.magic != MAGIC ? "bad magic" : msg);
        return fail(c);
    }
    airjet_update_derived(&tmp.md); /* never trust derived data from outside */
    Snapshot *s = snapshot_of(*FMUstate);
    if (!s) {
        s = (Snapshot *)calloc(1, sizeof(Snapshot));
        if (!s) {
            LOG_ERROR(c, "fmi2DeSerializeFMUstate: out of memory.");
            return fail(c);
        }
    }
    *s = tmp;
    *FMUstate = s;
    return fmi2OK;
}

/* --- derivatives: not provided ------------------------------------------------ */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    BEGIN("fmi2GetDirectionalDerivative", MASK_GetDirectionalDerivative);
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown,
        (void)dvUnknown;
    LOG_ERROR(c, "fmi2GetDirectionalDerivative is not provided (providesDirectionalDerivative=false).");
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    BEGIN("fmi2SetRealInputDerivatives", MASK_SetRealInputDerivatives);
    (void)vr, (void)nvr, (void)order, (void)value;
    LOG_ERROR(c, "fmi2SetRealInputDerivatives is not supported (canInterpolateInputs=false).");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    BEGIN("fmi2GetRealOutputDerivatives", MASK_GetRealOutputDerivatives);
    (void)vr, (void)nvr, (void)order, (void)value;
    LOG_ERROR(c, "fmi2GetRealOutputDerivatives is not supported (maxOutputDerivativeOrder=0).");
    return fmi2Error;
}

/* --- stepping ------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    BEGIN("fmi2DoStep", MASK_DoStep);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!(communicationStepSize > 0) || !isfinite(communicationStepSize)) {
        LOG_ERROR(c, "fmi2DoStep: communicationStepSize = %g must be a finite number > 0.",
                  communicationStepSize);
        return fail(c);
    }
    const double t = c->md.time;
    if (!(fabs(currentCommunicationPoint - t) <= 1e-9 * fmax(1.0, fabs(t)))) {
        LOG_ERROR(c, "fmi2DoStep: currentCommunicationPoint = %.17g s is not the FMU's time %.17g s.",
                  currentCommunicationPoint, t);
        return fail(c);
    }
    char msg[AIRJET_MSG_LEN];
    const double n0 = c->md.n_accepted, r0 = c->md.n_rejected;
    if (airjet_advance(&c->md, currentCommunicationPoint + communicationStepSize, msg, sizeof(msg))) {
        LOG_ERROR(c, "fmi2DoStep: %s.", msg);
        return fail(c);
    }
    log_message(c, fmi2OK, LOG_INTEGRATOR, "step to t = %.9g s: %.0f accepted, %.0f rejected steps",
                c->md.time, c->md.n_accepted - n0, c->md.n_rejected - r0);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
    BEGIN("fmi2CancelStep", MASK_CancelStep);
    return fmi2OK;
}

/* --- status inquiry ------------------------------------------------------- */

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    BEGIN("fmi2GetStatus", MASK_GetStatus);
    if (!value || s != fmi2DoStepStatus) {
        LOG_ERROR(c, "fmi2GetStatus: only fmi2DoStepStatus is available.");
        return fmi2Discard;
    }
    *value = fmi2OK; /* doStep is synchronous */
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    BEGIN("fmi2GetRealStatus", MASK_GetStatus);
    if (!value || s != fmi2LastSuccessfulTime) {
        LOG_ERROR(c, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is available.");
        return fmi2Discard;
    }
    *value = c->md.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {
    BEGIN("fmi2GetIntegerStatus", MASK_GetStatus);
    (void)s, (void)value;
    LOG_ERROR(c, "fmi2GetIntegerStatus: no integer status is available.");
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
    BEGIN("fmi2GetBooleanStatus", MASK_GetStatus);
    if (!value || s != fmi2Terminated) {
        LOG_ERROR(c, "fmi2GetBooleanStatus: only fmi2Terminated is available.");
        return fmi2Discard;
    }
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    BEGIN("fmi2GetStringStatus", MASK_GetStatus);
    (void)s, (void)value;
    LOG_ERROR(c, "fmi2GetStringStatus: no string status is available.");
    return fmi2Discard;
}
