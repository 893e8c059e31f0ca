/*
 * The FMU instance under both FMI adapters: state machine, logging, value checks,
 * step, FMU states and serialization (see instance.h).  The physics lives in model.c,
 * thrust.c, failures.c and dynamics.c; this file never computes any of it.
 *
 * Nothing here aborts: every function checks its arguments, logs what is wrong through
 * the importer's logger and returns a status.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "instance.h"
#include "registry.h"

const char *const AJ_LOG_CATEGORY_NAMES[AJ_N_LOG_CATEGORIES] = {
    "logEvents", "logStatusWarning", "logStatusError", "logIntegrator", "logAll"};

/* --- logging ----------------------------------------------------------------------------- */

void aj_log(const Instance *c, AjStatus status, int category, const char *fmt, ...) {
    if (!c || !c->emit) return;
    /* errors are not debug output: logged even with logging off (FMI 2.0, 2.1.3); an adapter whose
     * standard says otherwise filters them in its emit (FMI 3.0: fmi3_wrapper.c) */
    if (category != LOG_STATUS_ERROR && !c->logging_on) return;
    if (!c->category_on[category] && !c->category_on[LOG_ALL]) return;
    char buf[AIRJET_MSG_LEN + 128];
    va_list args;
    va_start(args, fmt);
    vsnprintf(buf, sizeof(buf), fmt, args);
    va_end(args);
    c->emit(c, status, AJ_LOG_CATEGORY_NAMES[category], buf);
}

static int category_index(const char *name) {
    for (int k = 0; k < AJ_N_LOG_CATEGORIES; k++)
        if (name && strcmp(name, AJ_LOG_CATEGORY_NAMES[k]) == 0) return k;
    return -1;
}

AjStatus aj_set_debug_logging(Instance *c, const char *function, int logging_on, size_t n,
                              const char *const categories[]) {
    if (n > 0 && !categories) {
        AJ_LOG_ERROR(c, "%s: categories is NULL but nCategories = %zu.", function, n);
        return AJ_ERROR;
    }
    /* check every category first: a refused call changes nothing */
    for (size_t i = 0; i < n; i++) {
        if (category_index(categories[i]) < 0) {
            AJ_LOG_ERROR(c, "%s: unknown log category \"%s\" (this FMU's are logEvents, logStatusWarning, "
                            "logStatusError, logIntegrator, logAll).",
                         function, categories[i] ? categories[i] : "(null)");
            return AJ_ERROR;
        }
    }
    c->logging_on = logging_on ? 1 : 0;
    for (int k = 0; k < AJ_N_LOG_CATEGORIES; k++) c->category_on[k] = n == 0 ? 1 : 0;
    c->category_on[LOG_STATUS_ERROR] = 1;
    for (size_t i = 0; i < n; i++) c->category_on[category_index(categories[i])] = 1;
    return AJ_OK;
}

/* --- life cycle and state machine -------------------------------------------------------- */

Instance *aj_instantiate(int fmi_version, unsigned long long magic, const char *function, const char *name,
                         const char *token, int logging_on, AjEmit *emit, AjFunction logger, void *env,
                         char *msg, size_t len) {
    if (!name || !name[0]) {
        snprintf(msg, len, "%s: missing instance name.", function);
        return NULL;
    }
    if (!token || strcmp(token, AIRJET_GUID) != 0) {
        snprintf(msg, len, "%s: %s \"%s\" does not match this FMU's \"%s\".", function,
                 fmi_version == 2 ? "GUID" : "instantiation token", token ? token : "(null)", AIRJET_GUID);
        return NULL;
    }
    Instance *c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) {
        snprintf(msg, len, "%s: out of memory.", function);
        return NULL;
    }
    if (aj_registry_add(AJ_REG_INSTANCE, c) != 0) {
        free(c);
        snprintf(msg, len, "%s: %d instances of %s are alive in this process, the most it keeps track of.",
                 function, AJ_REGISTRY_CAPACITY, AIRJET_MODEL_IDENTIFIER);
        return NULL;
    }
    c->magic = magic;
    c->fmi_version = fmi_version;
    c->emit = emit;
    c->logger = logger;
    c->env = env;
    snprintf(c->name, sizeof(c->name), "%s", name);
    c->logging_on = logging_on ? 1 : 0;
    for (int k = 0; k < AJ_N_LOG_CATEGORIES; k++) c->category_on[k] = 1;
    airjet_set_defaults(&c->md);
    c->state = AJ_INSTANTIATED;
    aj_log(c, AJ_OK, LOG_EVENTS, "instantiated %s (%d nozzles, %d detectors)", AIRJET_MODEL_IDENTIFIER,
           AIRJET_N_NOZZLES, AIRJET_N_DETECTORS);
    return c;
}

Instance *aj_instance_of(void *handle, unsigned long long magic) {
    /* looked up before it is read: a freed, foreign or garbage handle is never dereferenced */
    if (!aj_registry_has(AJ_REG_INSTANCE, handle)) return NULL;
    Instance *c = (Instance *)handle;
    return c->magic == magic ? c : NULL;
}

static void free_state_of(void *handle, void *owner);

void aj_free(Instance *c) {
    aj_registry_each(AJ_REG_STATE, free_state_of, c); /* the instance's states go with it */
    aj_registry_remove(AJ_REG_INSTANCE, c);
    c->magic = 0;
    free(c);
}

static const char *state_name(const Instance *c) {
    switch (c->state) {
    case AJ_INSTANTIATED: return "Instantiated";
    case AJ_INITIALIZATION_MODE: return "InitializationMode";
    case AJ_STEP_MODE: return c->fmi_version == 2 ? "StepComplete" : "StepMode";
    case AJ_TERMINATED: return "Terminated";
    case AJ_ERROR_STATE: return c->fmi_version == 2 ? "Error" : "Terminated (after an error)";
    }
    return "?";
}

int aj_allowed(Instance *c, const char *function, unsigned mask) {
    if (!c) return 0;
    if ((unsigned)c->state & mask) return 1;
    AJ_LOG_ERROR(c, "%s must not be called in the current state (%s).", function, state_name(c));
    return 0;
}

AjStatus aj_fail(Instance *c) {
    c->state = AJ_ERROR_STATE;
    return AJ_ERROR;
}

AjStatus aj_setup_experiment(Instance *c, const char *function, int tolerance_defined, double tolerance,
                             double start_time, int stop_time_defined, double stop_time) {
    if (tolerance_defined && !(tolerance > 0 && tolerance < 1)) {
        AJ_LOG_ERROR(c, "%s: tolerance = %g must be in (0, 1).", function, tolerance);
        return aj_fail(c);
    }
    if (!isfinite(start_time)) {
        AJ_LOG_ERROR(c, "%s: startTime = %g is not finite.", function, start_time);
        return aj_fail(c);
    }
    if (stop_time_defined && !(stop_time >= start_time)) {
        AJ_LOG_ERROR(c, "%s: stopTime = %g is before startTime = %g.", function, stop_time, start_time);
        return aj_fail(c);
    }
    c->tolerance_defined = tolerance_defined ? 1 : 0;
    c->tolerance = tolerance;
    c->start_time = start_time;
    return AJ_OK;
}

AjStatus aj_enter_initialization_mode(Instance *c) {
    c->state = AJ_INITIALIZATION_MODE;
    return AJ_OK;
}

AjStatus aj_exit_initialization_mode(Instance *c, const char *function) {
    char msg[AIRJET_MSG_LEN];
    if (airjet_initialize(&c->md, c->start_time, msg, sizeof(msg))) {
        AJ_LOG_ERROR(c, "%s: %s.", function, msg);
        return aj_fail(c);
    }
    c->md.tol_used = airjet_tolerance_in_use(&c->md, c->tolerance_defined, c->tolerance);
    c->state = AJ_STEP_MODE;
    aj_log(c, AJ_OK, LOG_EVENTS,
           "initialized at t = %g s: (x, y, theta) = (%g mm, %g mm, %g rad), numerics %s, tolerance in use %g%s",
           c->md.time, 1e3 * c->md.s[0], 1e3 * c->md.s[1], c->md.s[2],
           c->md.numerics == AIRJET_NUMERICS_PAPER_ODE45 ? "paper-ode45" : "switch-located", c->md.tol_used,
           c->md.numerics == AIRJET_NUMERICS_PAPER_ODE45 ? " (rtol)" : " m");
    return AJ_OK;
}

AjStatus aj_terminate(Instance *c) {
    c->state = AJ_TERMINATED;
    return AJ_OK;
}

AjStatus aj_reset(Instance *c) {
    airjet_set_defaults(&c->md);
    c->start_time = 0;
    c->tolerance_defined = 0;
    c->state = AJ_INSTANTIATED;
    return AJ_OK;
}

/* What airjet_advance changes (dynamics.c: the state, the time, the integrator's memory and
 * statistics, the outputs' validity): saved before a step to go back to after a failed one,
 * instead of a copy of the whole ModelData (kilobytes) every period. */
typedef struct {
    double time, s[AIRJET_N_STATES], h, n_accepted, n_rejected, n_rhs, n_events;
    int outputs_valid;
} StepStart;

static StepStart step_start(const ModelData *md) {
    StepStart b;
    b.time = md->time;
    memcpy(b.s, md->s, sizeof(b.s));
    b.h = md->h;
    b.n_accepted = md->n_accepted, b.n_rejected = md->n_rejected, b.n_rhs = md->n_rhs, b.n_events = md->n_events;
    b.outputs_valid = md->outputs_valid;
    return b;
}

static void back_to(ModelData *md, const StepStart *b) {
    md->time = b->time;
    memcpy(md->s, b->s, sizeof(b->s));
    md->h = b->h;
    md->n_accepted = b->n_accepted, md->n_rejected = b->n_rejected, md->n_rhs = b->n_rhs, md->n_events = b->n_events;
    md->outputs_valid = b->outputs_valid;
}

AjStatus aj_do_step(Instance *c, const char *function, double t, double h) {
    if (!(h > 0) || !isfinite(h)) {
        AJ_LOG_ERROR(c, "%s: communicationStepSize = %g must be a finite number > 0.", function, h);
        return aj_fail(c);
    }
    const double now = c->md.time;
    if (!(fabs(t - now) <= 1e-9 * fmax(1.0, fabs(now)))) {
        AJ_LOG_ERROR(c, "%s: currentCommunicationPoint = %.17g s is not the FMU's time %.17g s.", function, t,
                     now);
        return aj_fail(c);
    }
    /* The step ends at t + h, the master's communication point (FMI 2.0, 4.2.2: "The slave must
     * integrate until time instant tc_i+1 = tc_i + hc_i"); from a point t a little off the FMU's
     * time this is the standard's own remedy, integrating over (t - now) + h.  A step that would
     * end at or before the FMU's time (t a little before it, h smaller than the difference)
     * leaves the state where it is: time never moves backwards. */
    double t_end = t + h;
    if (!(t_end > now)) {
        aj_log(c, AJ_OK, LOG_INTEGRATOR,
               "%s: the step from %.17g s by %g s ends at or before the FMU's time %.17g s: state unchanged",
               function, t, h, now);
        t_end = now;
    }
    char msg[AIRJET_MSG_LEN];
    const double n0 = c->md.n_accepted, r0 = c->md.n_rejected, e0 = c->md.n_events;
    const StepStart before = step_start(&c->md);
    if (airjet_advance(&c->md, t_end, msg, sizeof(msg))) {
        /* "fmi2Error - the communication step could not be carried out at all": the FMU stays at
         * the communication point it started from, with the state it had there */
        back_to(&c->md, &before);
        AJ_LOG_ERROR(c, "%s: %s; the FMU stays at t = %.17g s.", function, msg, now);
        return aj_fail(c);
    }
    aj_log(c, AJ_OK, LOG_INTEGRATOR, "step to t = %.9g s: %.0f accepted, %.0f rejected steps, %.0f events located",
           c->md.time, c->md.n_accepted - n0, c->md.n_rejected - r0, c->md.n_events - e0);
    return AJ_OK;
}

/* --- values ------------------------------------------------------------------------------ */

/* The value of scalar variable vr (resolved, so a valid index of the table); -1: the time. */
static double scalar(ModelData *md, int vr) {
    if (vr < 0) return md->time;
    const VariableInfo *info = &AIRJET_VARIABLES[vr];
    const char *p = (const char *)md + info->offset;
    return info->type == AIRJET_REAL ? *(const double *)p : (double)*(const int *)p;
}

/* References resolved once per call and kept here when they fit (the period's calls do: 96
 * valves, 100 detectors), so that the check and store passes do not resolve them again. */
#define AJ_CACHE 256

/* Resolve every reference and count the values they address; (size_t)-1 after a logged error.
 * With nvr <= AJ_CACHE, cache[i] holds the resolved variable of vr[i]. */
static size_t count_values(Instance *c, const char *function, const AjAccess *a, const unsigned vr[], size_t nvr,
                           const void *values, size_t n_values, AjVariable cache[AJ_CACHE]) {
    if (nvr > 0 && (!vr || !values)) {
        AJ_LOG_ERROR(c, "%s: vr or value is NULL but nvr = %zu.", function, nvr);
        return (size_t)-1;
    }
    size_t n = 0;
    AjVariable v;
    for (size_t i = 0; i < nvr; i++) {
        AjVariable *out = nvr <= AJ_CACHE ? &cache[i] : &v;
        if (!a->resolve(vr[i], out)) {
            AJ_LOG_ERROR(c, "%s: unknown %s value reference %u.", function, a->type_name, vr[i]);
            return (size_t)-1;
        }
        n += out->count;
    }
    if (a->counted && n != n_values) {
        AJ_LOG_ERROR(c, "%s: nValues = %zu, the value references address %zu values.", function, n_values, n);
        return (size_t)-1;
    }
    return n;
}

/* The resolved variable of vr[i]: from the cache when the call's references fit in it. */
static const AjVariable *resolved(const AjAccess *a, const unsigned vr[], size_t nvr, size_t i,
                                  const AjVariable cache[AJ_CACHE], AjVariable *v) {
    if (nvr <= AJ_CACHE) return &cache[i];
    a->resolve(vr[i], v);
    return v;
}

AjStatus aj_get(Instance *c, const char *function, const AjAccess *a, const unsigned vr[], size_t nvr,
                void *values, size_t n_values) {
    AjVariable cache[AJ_CACHE];
    if (count_values(c, function, a, vr, nvr, values, n_values, cache) == (size_t)-1) return aj_fail(c);
    if (!c->md.outputs_valid) airjet_update_outputs(&c->md);
    size_t k = 0;
    AjVariable v;
    for (size_t i = 0; i < nvr; i++) {
        const AjVariable *r = resolved(a, vr, nvr, i, cache, &v);
        for (unsigned e = 0; e < r->count; e++, k++)
            a->write(values, k, scalar(&c->md, r->first < 0 ? -1 : r->first + (int)e));
    }
    return AJ_OK;
}

/* May variable v (value reference vr of the call) be set in the instance's current state? */
static int settable(Instance *c, const char *function, const AjVariable *v, unsigned vr) {
    if (v->causality == AIRJET_OUTPUT) {
        AJ_LOG_ERROR(c, "%s: %s (value reference %u) is an output and cannot be set.", function, v->name, vr);
        return 0;
    }
    if (v->causality == AIRJET_PARAMETER && c->state == AJ_STEP_MODE) {
        AJ_LOG_ERROR(c, "%s: %s (value reference %u) is a fixed parameter and cannot be set after "
                        "initialization.", function, v->name, vr);
        return 0;
    }
    if (v->causality != AIRJET_PARAMETER && v->causality != AIRJET_INPUT) {
        AJ_LOG_ERROR(c, "%s: %s (value reference %u) cannot be set.", function, v->name, vr);
        return 0;
    }
    return 1;
}

AjStatus aj_set(Instance *c, const char *function, const AjAccess *a, const unsigned vr[], size_t nvr,
                const void *values, size_t n_values) {
    AjVariable cache[AJ_CACHE];
    double read[AJ_CACHE]; /* the values read by the check pass, stored by the second */
    const size_t n = count_values(c, function, a, vr, nvr, values, n_values, cache);
    if (n == (size_t)-1) return aj_fail(c);
    const int keep = n <= AJ_CACHE;
    char msg[AIRJET_MSG_LEN];
    AjVariable v;
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        const AjVariable *r = resolved(a, vr, nvr, i, cache, &v);
        if (!settable(c, function, r, vr[i])) return aj_fail(c);
        for (unsigned e = 0; e < r->count; e++, k++) {
            const double x = a->read(values, k);
            if (keep) read[k] = x;
            if (airjet_check_value((unsigned)r->first + e, x, msg, sizeof(msg))) {
                AJ_LOG_ERROR(c, "%s: %s (value reference %u).", function, msg, vr[i]);
                return aj_fail(c);
            }
        }
    }
    k = 0;
    for (size_t i = 0; i < nvr; i++) {
        const AjVariable *r = resolved(a, vr, nvr, i, cache, &v);
        for (unsigned e = 0; e < r->count; e++, k++) {
            const VariableInfo *info = &AIRJET_VARIABLES[(unsigned)r->first + e];
            const double x = keep ? read[k] : a->read(values, k);
            char *p = (char *)&c->md + info->offset;
            if (info->type == AIRJET_REAL) *(double *)p = x;
            else *(int *)p = (int)x;
        }
    }
    c->md.outputs_valid = 0;
    if (c->state != AJ_STEP_MODE) { /* parameters: derived data and initial state follow them */
        airjet_update_derived(&c->md);
        airjet_set_initial_state(&c->md);
    }
    return AJ_OK;
}

/* --- FMU states -------------------------------------------------------------------------- */

/* Which model a state belongs to: checked before anything else of a state is read or copied,
 * so that a state of another AirJet model (same adapter, same magic, but another layout and
 * another ModelData size) is refused instead of being copied over this instance.  It leads the
 * snapshot and has the same layout in every AirJet model. */
typedef struct {
    unsigned long long model_hash; /* FNV-1a of the model identifier and the GUID */
    int n_nozzles, n_detectors;
    unsigned long long size; /* sizeof(Snapshot) */
    char model[32];          /* model identifier, for the messages */
} ModelTag;

/* What an FMU state holds: the model data and the state machine's state. */
typedef struct {
    unsigned long long magic; /* the instance's magic while the snapshot is alive */
    ModelTag tag;
    InstanceState state;
    double start_time;
    ModelData md;
} Snapshot;

/* An FMU state handle: the snapshot and the instance it belongs to (not serialized). */
typedef struct {
    const Instance *owner;
    Snapshot snap;
} StateBox;

static void free_state_of(void *handle, void *owner) {
    StateBox *b = (StateBox *)handle; /* a live state: the registry holds it */
    if (b->owner == owner) {
        aj_registry_remove(AJ_REG_STATE, b);
        b->snap.magic = 0;
        free(b);
    }
}

/* Serialized form, version 3 (portable): every field written explicitly, little-endian, in a
 * fixed order, whatever the compiler's struct layout or the machine's byte order:
 *   "AirJetState" (16 bytes, zero-padded), u32 version = 3, u32 FMI version (2 or 3),
 *   model identifier (32 bytes), GUID or instantiation token (48 bytes), u32 payload bytes,
 *   the payload: every variable of the table in value-reference order (Real: IEEE 754 binary64,
 *   Integer and Boolean: i32), then the state machine's state (u32), the start time, the time,
 *   the integrator's next step and tolerance in use (f64), outputs_valid (i32) and the four
 *   integrator counters (f64),
 *   u64 FNV-1a checksum of everything before it.
 * Derived data (nozzle gains, the polygon) are recomputed from the parameters on reading. */
#define SERIAL_NAME "AirJetState"
#define SERIAL_VERSION 3u
#define SERIAL_HEADER (16 + 4 + 4 + 32 + 48 + 4)
#define SERIAL_EXTRA (4 + 8 + 8 + 8 + 8 + 4 + 4 * 8)

static size_t payload_size(void) {
    size_t n = SERIAL_EXTRA;
    for (unsigned vr = 0; vr < (unsigned)AIRJET_N_VARIABLES; vr++)
        n += AIRJET_VARIABLES[vr].type == AIRJET_REAL ? 8 : 4;
    return n;
}

#define SERIAL_SIZE (SERIAL_HEADER + payload_size() + 8)

static unsigned char *put_u32(unsigned char *p, uint32_t v) {
    for (int k = 0; k < 4; k++) p[k] = (unsigned char)(v >> (8 * k));
    return p + 4;
}
static unsigned char *put_u64(unsigned char *p, uint64_t v) {
    for (int k = 0; k < 8; k++) p[k] = (unsigned char)(v >> (8 * k));
    return p + 8;
}
static unsigned char *put_f64(unsigned char *p, double x) {
    uint64_t v;
    memcpy(&v, &x, sizeof(v));
    return put_u64(p, v);
}
static unsigned char *put_text(unsigned char *p, const char *text, size_t n) {
    memset(p, 0, n);
    memcpy(p, text, strlen(text) < n ? strlen(text) : n - 1);
    return p + n;
}
static uint32_t get_u32(const unsigned char **p) {
    uint32_t v = 0;
    for (int k = 3; k >= 0; k--) v = (v << 8) | (*p)[k];
    *p += 4;
    return v;
}
static uint64_t get_u64(const unsigned char **p) {
    uint64_t v = 0;
    for (int k = 7; k >= 0; k--) v = (v << 8) | (*p)[k];
    *p += 8;
    return v;
}
static double get_f64(const unsigned char **p) {
    uint64_t v = get_u64(p);
    double x;
    memcpy(&x, &v, sizeof(x));
    return x;
}
/* a fixed-size text field as a C string (non-printable characters shown as '?') */
static void get_text(const unsigned char **p, size_t n, char *out) {
    for (size_t k = 0; k < n; k++) out[k] = ((*p)[k] >= 32 && (*p)[k] < 127) ? (char)(*p)[k] : ((*p)[k] ? '?' : 0);
    out[n] = '\0';
    *p += n;
}

static ModelTag this_model(void) {
    ModelTag t;
    memset(&t, 0, sizeof(t));
    char id[sizeof(AIRJET_MODEL_IDENTIFIER) + sizeof(AIRJET_GUID) + 1];
    snprintf(id, sizeof(id), "%s/%s", AIRJET_MODEL_IDENTIFIER, AIRJET_GUID);
    t.model_hash = airjet_checksum((const unsigned char *)id, strlen(id));
    t.n_nozzles = AIRJET_N_NOZZLES;
    t.n_detectors = AIRJET_N_DETECTORS;
    t.size = sizeof(Snapshot);
    snprintf(t.model, sizeof(t.model), "%s", AIRJET_MODEL_IDENTIFIER);
    return t;
}

/* 1 if tag is this model's, else 0 with a message saying whose it is. */
static int same_model(const ModelTag *tag, char *msg, size_t len) {
    const ModelTag mine = this_model();
    if (tag->model_hash == mine.model_hash && tag->n_nozzles == mine.n_nozzles &&
        tag->n_detectors == mine.n_detectors && tag->size == mine.size)
        return 1;
    char other[sizeof(tag->model) + 1];
    memcpy(other, tag->model, sizeof(tag->model));
    other[sizeof(tag->model)] = '\0';
    for (char *p = other; *p; p++)
        if (*p < 32 || *p > 126) *p = '?';
    snprintf(msg, len, "a state of %s (%d nozzles, %d detectors), not of %s (%d nozzles, %d detectors)",
             other[0] ? other : "another model", tag->n_nozzles, tag->n_detectors, AIRJET_MODEL_IDENTIFIER,
             AIRJET_N_NOZZLES, AIRJET_N_DETECTORS);
    return 0;
}

/* The state behind a handle: a live state (the registry is asked before anything is read) of
 * this instance, of this adapter and of this model; else NULL with the reason in msg. */
static StateBox *box_of_why(const Instance *c, void *state, char *msg, size_t len) {
    const char *arg = c->fmi_version == 2 ? "FMUstate" : "FMUState";
    if (!state) {
        snprintf(msg, len, "%s is NULL", arg);
        return NULL;
    }
    if (!aj_registry_has(AJ_REG_STATE, state)) {
        snprintf(msg, len, "%s is not a live state of %s (freed, of another FMU, or not a state)", arg,
                 AIRJET_MODEL_IDENTIFIER);
        return NULL;
    }
    StateBox *b = (StateBox *)state;
    if (b->owner != c) { /* a live state's owner is alive: its states are freed with it */
        snprintf(msg, len, "%s is a state of instance \"%s\", not of \"%s\": a state belongs to the instance "
                 "that made it (serialize and deserialize it to move it)", arg, b->owner->name, c->name);
        return NULL;
    }
    if (b->snap.magic != c->magic) {
        snprintf(msg, len, "%s is not a state of this adapter", arg);
        return NULL;
    }
    char why[AIRJET_MSG_LEN / 2];
    if (!same_model(&b->snap.tag, why, sizeof(why))) {
        snprintf(msg, len, "%s is %s", arg, why);
        return NULL;
    }
    return b;
}

static Snapshot *snapshot_of_why(const Instance *c, void *state, char *msg, size_t len) {
    StateBox *b = box_of_why(c, state, msg, len);
    return b ? &b->snap : NULL;
}

/* An importer's known mistake: the state itself where the address of the state variable is due. */
static int state_passed_by_value(Instance *c, const char *function, void **state) {
    if (!aj_registry_has(AJ_REG_STATE, (void *)state)) return 0;
    AJ_LOG_ERROR(c, "%s: %s points to a state itself, not to a variable holding one (pass &state).", function,
                 c->fmi_version == 2 ? "FMUstate" : "FMUState");
    return 1;
}

/* The state *state reused (a live state of this instance) or a new one, entered in the registry;
 * NULL (logged) when out of memory or too many states are alive. */
static StateBox *box_for(Instance *c, const char *function, void **state) {
    char msg[AIRJET_MSG_LEN];
    StateBox *b = box_of_why(c, *state, msg, sizeof(msg));
    if (b) return b;
    if (!(b = (StateBox *)calloc(1, sizeof(StateBox)))) {
        AJ_LOG_ERROR(c, "%s: out of memory.", function);
        return NULL;
    }
    if (aj_registry_add(AJ_REG_STATE, b) != 0) {
        free(b);
        AJ_LOG_ERROR(c, "%s: %d FMU states are alive in this process, the most it keeps track of; free some.",
                     function, AJ_REGISTRY_CAPACITY);
        return NULL;
    }
    b->owner = c;
    return b;
}

AjStatus aj_get_state(Instance *c, const char *function, void **state) {
    if (!state) {
        AJ_LOG_ERROR(c, "%s: FMUstate is NULL.", function);
        return aj_fail(c);
    }
    if (state_passed_by_value(c, function, state)) return aj_fail(c);
    StateBox *b = box_for(c, function, state);
    if (!b) return aj_fail(c);
    Snapshot *s = &b->snap;
    s->magic = c->magic;
    s->tag = this_model();
    s->state = c->state;
    s->start_time = c->start_time;
    s->md = c->md;
    *state = b;
    return AJ_OK;
}

AjStatus aj_set_state(Instance *c, const char *function, void *state) {
    char msg[AIRJET_MSG_LEN];
    const Snapshot *s = snapshot_of_why(c, state, msg, sizeof(msg));
    if (!s) { /* checked before anything is copied: the instance keeps its model data */
        AJ_LOG_ERROR(c, "%s: %s.", function, msg);
        return aj_fail(c);
    }
    c->state = s->state;
    c->start_time = s->start_time;
    c->md = s->md;
    return AJ_OK;
}

AjStatus aj_free_state(Instance *c, const char *function, void **state) {
    if (!state) return AJ_OK; /* nothing to free */
    if (state_passed_by_value(c, function, state)) return aj_fail(c);
    if (!*state) return AJ_OK;
    char msg[AIRJET_MSG_LEN];
    StateBox *b = box_of_why(c, *state, msg, sizeof(msg));
    if (!b) {
        AJ_LOG_ERROR(c, "%s: %s.", function, msg);
        return aj_fail(c);
    }
    aj_registry_remove(AJ_REG_STATE, b);
    b->snap.magic = 0;
    free(b);
    *state = NULL;
    return AJ_OK;
}

AjStatus aj_serialized_state_size(Instance *c, const char *function, void *state, size_t *size) {
    char msg[AIRJET_MSG_LEN];
    if (!snapshot_of_why(c, state, msg, sizeof(msg))) {
        AJ_LOG_ERROR(c, "%s: %s.", function, msg);
        return aj_fail(c);
    }
    if (!size) {
        AJ_LOG_ERROR(c, "%s: size is NULL.", function);
        return aj_fail(c);
    }
    *size = SERIAL_SIZE;
    return AJ_OK;
}

AjStatus aj_serialize_state(Instance *c, const char *function, void *state, unsigned char *bytes, size_t size) {
    char msg[AIRJET_MSG_LEN];
    const Snapshot *s = snapshot_of_why(c, state, msg, sizeof(msg));
    if (!s) {
        AJ_LOG_ERROR(c, "%s: %s.", function, msg);
        return aj_fail(c);
    }
    if (!bytes || size < SERIAL_SIZE) {
        AJ_LOG_ERROR(c, "%s: invalid FMUstate, buffer or size %zu (need %zu).", function, size,
                     (size_t)SERIAL_SIZE);
        return aj_fail(c);
    }
    unsigned char *p = put_text(bytes, SERIAL_NAME, 16);
    p = put_u32(p, SERIAL_VERSION);
    p = put_u32(p, (uint32_t)c->fmi_version);
    p = put_text(p, AIRJET_MODEL_IDENTIFIER, 32);
    p = put_text(p, AIRJET_GUID, 48);
    p = put_u32(p, (uint32_t)payload_size());
    ModelData md = s->md; /* a copy: the variable table's references are to a ModelData */
    for (unsigned vr = 0; vr < (unsigned)AIRJET_N_VARIABLES; vr++)
        p = AIRJET_VARIABLES[vr].type == AIRJET_REAL ? put_f64(p, *airjet_real_ref(&md, vr))
                                                      : put_u32(p, (uint32_t)*airjet_int_ref(&md, vr));
    p = put_u32(p, (uint32_t)s->state);
    p = put_f64(p, s->start_time);
    p = put_f64(p, md.time);
    p = put_f64(p, md.h);
    p = put_f64(p, md.tol_used);
    p = put_u32(p, (uint32_t)md.outputs_valid);
    p = put_f64(p, md.n_accepted);
    p = put_f64(p, md.n_rejected);
    p = put_f64(p, md.n_rhs);
    p = put_f64(p, md.n_events);
    put_u64(p, airjet_checksum(bytes, (size_t)(p - bytes)));
    return AJ_OK;
}

/* Check a deserialized snapshot's contents as strictly as set calls would. */
static int valid_snapshot(const Snapshot *s, char *msg, size_t len) {
    if (airjet_check_state(&s->md, msg, len)) return 0;
    const unsigned state = (unsigned)s->state; /* exactly one state: a state saved after an error too */
    if (!(state & AJ_ANY_STATE) || (state & (state - 1))) {
        snprintf(msg, len, "invalid state machine state %d", (int)s->state);
        return 0;
    }
    if (!isfinite(s->start_time)) {
        snprintf(msg, len, "invalid start time");
        return 0;
    }
    return 1;
}

/* The header of a serialized state, checked: 1, or 0 with what it is instead in msg. */
static int check_header(const Instance *c, const unsigned char *bytes, size_t size, char *msg, size_t len) {
    const char *token = c->fmi_version == 2 ? "GUID" : "instantiation token";
    char name[17], model[33], guid[49];
    const unsigned char *p = bytes;
    if (size < SERIAL_HEADER) {
        snprintf(msg, len, "not a serialized state of %s: %zu bytes, shorter than a state's header", AIRJET_MODEL_IDENTIFIER,
                 size);
        return 0;
    }
    get_text(&p, 16, name);
    if (strcmp(name, SERIAL_NAME) != 0) {
        int old = strncmp(name, SERIAL_NAME, strlen(SERIAL_NAME)) == 0; /* "AirJetState/2": version 2 */
        snprintf(msg, len, "not a serialized state of %s with %s %s: %s", AIRJET_MODEL_IDENTIFIER, token, AIRJET_GUID,
                 old ? "format version 2 (the struct-layout format of earlier builds); this FMU reads version 3"
                     : "no AirJet state header");
        return 0;
    }
    const uint32_t version = get_u32(&p), fmi = get_u32(&p);
    get_text(&p, 32, model);
    get_text(&p, 48, guid);
    if (version != SERIAL_VERSION) {
        snprintf(msg, len, "not a serialized state of %s with %s %s: format version %u; this FMU reads version %u",
                 AIRJET_MODEL_IDENTIFIER, token, AIRJET_GUID, (unsigned)version, SERIAL_VERSION);
        return 0;
    }
    if (fmi != (uint32_t)c->fmi_version) {
        snprintf(msg, len, "not a serialized state of %s with %s %s: serialized by an FMI %u.0 instance, this one is "
                 "FMI %d.0", AIRJET_MODEL_IDENTIFIER, token, AIRJET_GUID, (unsigned)fmi, c->fmi_version);
        return 0;
    }
    if (strcmp(model, AIRJET_MODEL_IDENTIFIER) != 0 || strcmp(guid, AIRJET_GUID) != 0) {
        snprintf(msg, len, "not a serialized state of %s with %s %s: a state of %s with %s %s (another layout or build)",
                 AIRJET_MODEL_IDENTIFIER, token, AIRJET_GUID, model, token, guid);
        return 0;
    }
    return 1;
}

AjStatus aj_deserialize_state(Instance *c, const char *function, const unsigned char *bytes, size_t size,
                              void **state) {
    if (!bytes || !state) {
        AJ_LOG_ERROR(c, "%s: serializedState or FMUstate is NULL.", function);
        return aj_fail(c);
    }
    char msg[AIRJET_MSG_LEN];
    if (!check_header(c, bytes, size, msg, sizeof(msg))) {
        AJ_LOG_ERROR(c, "%s: %s.", function, msg);
        return aj_fail(c);
    }
    if (size != SERIAL_SIZE) {
        AJ_LOG_ERROR(c, "%s: %zu bytes given, a state of %s has %zu.", function, size, AIRJET_MODEL_IDENTIFIER,
                     (size_t)SERIAL_SIZE);
        return aj_fail(c);
    }
    const unsigned char *p = bytes + SERIAL_HEADER - 4;
    if (get_u32(&p) != (uint32_t)payload_size()) {
        AJ_LOG_ERROR(c, "%s: invalid contents: a payload of another variable table.", function);
        return aj_fail(c);
    }
    const unsigned char *end = bytes + SERIAL_SIZE - 8;
    const unsigned char *q = end;
    if (get_u64(&q) != airjet_checksum(bytes, (size_t)(end - bytes))) {
        AJ_LOG_ERROR(c, "%s: checksum mismatch, the state is corrupted.", function);
        return aj_fail(c);
    }
    Snapshot tmp;
    memset(&tmp, 0, sizeof(tmp));
    tmp.magic = c->magic;
    tmp.tag = this_model();
    airjet_set_defaults(&tmp.md);
    for (unsigned vr = 0; vr < (unsigned)AIRJET_N_VARIABLES; vr++) {
        if (AIRJET_VARIABLES[vr].type == AIRJET_REAL)
            *airjet_real_ref(&tmp.md, vr) = get_f64(&p);
        else
            *airjet_int_ref(&tmp.md, vr) = (int)(int32_t)get_u32(&p);
    }
    tmp.state = (InstanceState)get_u32(&p);
    tmp.start_time = get_f64(&p);
    tmp.md.time = get_f64(&p);
    tmp.md.h = get_f64(&p);
    tmp.md.tol_used = get_f64(&p);
    tmp.md.outputs_valid = (int)(int32_t)get_u32(&p);
    tmp.md.n_accepted = get_f64(&p);
    tmp.md.n_rejected = get_f64(&p);
    tmp.md.n_rhs = get_f64(&p);
    tmp.md.n_events = get_f64(&p);
    if (!valid_snapshot(&tmp, msg, sizeof(msg))) {
        AJ_LOG_ERROR(c, "%s: invalid contents: %s.", function, msg);
        return aj_fail(c);
    }
    airjet_update_derived(&tmp.md); /* never trust derived data from outside */
    if (state_passed_by_value(c, function, state)) return aj_fail(c);
    StateBox *b = box_for(c, function, state);
    if (!b) return aj_fail(c);
    b->snap = tmp;
    *state = b;
    return AJ_OK;
}
