/*
 * The FMI 2.0 co-simulation shell of AirJet's learning FMUs (the surface's cells, one cell, the reward):
 * the instance, its state machine, the checks of every call, the FMU states and the tables files.
 * A kind's file defines, before it includes this one:
 *
 *   KIND_GUID, KIND_MAGIC        its instantiation token and the instance's magic word;
 *   Dynamic                      what changes during a run, FMU states and tables files hold it whole;
 *                                it begins with DYNAMIC_HEADER (fmi2_shell_state.h) and has `AjEpisode ep`;
 *   Inputs                       the inputs the master sets (not in the FMU state);
 *   kind_fresh(Dynamic *)        a fresh run and fresh tables (0, or -1);
 *   kind_begin(Instance *)       the parameters into the run, when initialization ends;
 *   kind_period(Instance *)      one fmi2DoStep;
 *   kind_fits(const Dynamic *)   a state or a tables file of this build;
 *   kind_take_tables(Dynamic *into, const Dynamic *file)   the tables of a file, the run kept;
 *   kind_restored(Dynamic *)     after a state was copied in (pointers of this process);
 *
 * and after it the value functions (fmi2Get/Set Real, Integer, Boolean, String), with the helpers
 * here.  Every call checks its instance and its arguments; a bad call gets fmi2Error and a log
 * message, never a crash.
 */
#ifndef AIRJET_FMI2_SHELL_H
#define AIRJET_FMI2_SHELL_H

#include "fmi2Functions.h"
#include "registry.h"

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "fmi2_shell_state.h"

#define PATH_MAX_ 1024
#if defined(__GNUC__)
#define SHELL_MAY_BE_UNUSED __attribute__((unused)) /* a kind without tables files has no paths */
#else
#define SHELL_MAY_BE_UNUSED
#endif

typedef enum { S_INSTANTIATED, S_INITIALIZATION, S_STEPPING, S_TERMINATED, S_ERROR } RunState;
#define BIT(s) (1u << (s))
#define ANY 0x1fu
#define BEFORE_INIT BIT(S_INSTANTIATED)
#define SETTABLE (BIT(S_INSTANTIATED) | BIT(S_INITIALIZATION) | BIT(S_STEPPING))
#define FIXED (BIT(S_INSTANTIATED) | BIT(S_INITIALIZATION)) /* when a fixed parameter may be set */

typedef struct {
    unsigned magic;
    fmi2CallbackFunctions cb;
    char name[64];
    int logging;
    RunState state;
    Inputs in;
    char tables_in[PATH_MAX_], tables_out[PATH_MAX_];
    int written; /* tables_out holds the tables as they are */
    Dynamic d;
} Instance;

static int kind_fresh(Dynamic *d);
static void kind_begin(Instance *c);
static void kind_period(Instance *c);
static int kind_fits(const Dynamic *d);
static void kind_take_tables(Dynamic *into, const Dynamic *file);
static void kind_restored(Dynamic *d);

static void logf_(Instance *c, fmi2Status status, const char *message) {
    if (c != NULL && c->cb.logger != NULL && (c->logging || status >= fmi2Warning))
        c->cb.logger(c->cb.componentEnvironment, c->name, status, "logStatusError", "%s", message);
}

static const char *state_name(RunState s) {
    switch (s) {
    case S_INSTANTIATED: return "Instantiated";
    case S_INITIALIZATION: return "Initialization Mode";
    case S_STEPPING: return "Step Mode";
    case S_TERMINATED: return "Terminated";
    default: return "Error";
    }
}

static Instance *checked(fmi2Component comp, const char *fn, unsigned allowed) {
    Instance *c = (Instance *)comp;
    if (!aj_registry_has(AJ_REG_INSTANCE, comp) || c->magic != KIND_MAGIC) return NULL; /* looked up before read */
    if (!(allowed & BIT(c->state))) {
        char msg[160];
        snprintf(msg, sizeof msg, "%s: not allowed in state %s", fn, state_name(c->state));
        logf_(c, fmi2Error, msg);
        return NULL;
    }
    return c;
}

/* the header of a fresh Dynamic */
static void dynamic_header(Dynamic *d) {
    d->magic = STATE_MAGIC, d->version = STATE_VERSION, d->kind_magic = KIND_MAGIC, d->bytes = (uint32_t)sizeof *d;
}

static int fits(const Dynamic *d) {
    return d->magic == STATE_MAGIC && d->version == STATE_VERSION && d->kind_magic == KIND_MAGIC &&
           d->bytes == (uint32_t)sizeof *d && kind_fits(d);
}

static int fresh(Instance *c) {
    memset(&c->d, 0, sizeof c->d);
    dynamic_header(&c->d);
    return kind_fresh(&c->d);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *c;
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) return NULL;
    if (fmuType != fmi2CoSimulation || fmuGUID == NULL || strcmp(fmuGUID, KIND_GUID) != 0) {
        if (functions->logger != NULL)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "?", fmi2Error,
                              "logStatusError", "fmi2Instantiate: expected fmi2CoSimulation and GUID %s", KIND_GUID);
        return NULL;
    }
    c = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (c == NULL) return NULL;
    if (aj_registry_add(AJ_REG_INSTANCE, c) != 0) {
        functions->freeMemory(c);
        return NULL;
    }
    memset(c, 0, sizeof *c);
    c->magic = KIND_MAGIC;
    c->cb = *functions;
    if (instanceName != NULL) strncpy(c->name, instanceName, sizeof c->name - 1);
    c->logging = loggingOn ? 1 : 0;
    c->state = S_INSTANTIATED;
    if (fresh(c) != 0) {
        aj_registry_remove(AJ_REG_INSTANCE, c);
        functions->freeMemory(c);
        return NULL;
    }
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = checked(comp, "fmi2FreeInstance", ANY);
    if (c != NULL) {
        fmi2CallbackFreeMemory release = c->cb.freeMemory;
        aj_registry_remove(AJ_REG_INSTANCE, c);
        c->magic = 0;
        release(c);
    }
}

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *c = checked(comp, "fmi2SetDebugLogging", ANY);
    if (c == NULL || (nCategories > 0 && categories == NULL)) return fmi2Error;
    c->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined, (void)tolerance, (void)startTime, (void)stopTimeDefined, (void)stopTime;
    return checked(comp, "fmi2SetupExperiment", BEFORE_INIT) ? fmi2OK : fmi2Error;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Instance *c = checked(comp, "fmi2EnterInitializationMode", BEFORE_INIT);
    if (c == NULL) return fmi2Error;
    c->state = S_INITIALIZATION;
    return fmi2OK;
}

/* Read a tables file (a serialized state) into the tables; 0, or -1 with a log message. */
static int read_tables(Instance *c) {
    Dynamic *d = (Dynamic *)c->cb.allocateMemory(1, sizeof(Dynamic));
    FILE *f;
    size_t n;
    char extra;
    char msg[PATH_MAX_ + 160];
    if (d == NULL) {
        logf_(c, fmi2Error, "tables_in: out of memory");
        return -1;
    }
    f = fopen(c->tables_in, "rb");
    if (f == NULL) {
        snprintf(msg, sizeof msg, "tables_in %s: cannot be opened", c->tables_in);
        logf_(c, fmi2Error, msg);
        c->cb.freeMemory(d);
        return -1;
    }
    n = fread(d, 1, sizeof *d, f);
    if (n != sizeof *d || fread(&extra, 1, 1, f) != 0 || !fits(d)) {
        snprintf(msg, sizeof msg, "tables_in %s: not a tables file of this FMU (%lu bytes read, expected %lu)",
                 c->tables_in, (unsigned long)n, (unsigned long)sizeof *d);
        logf_(c, fmi2Error, msg);
        fclose(f);
        c->cb.freeMemory(d);
        return -1;
    }
    fclose(f);
    kind_take_tables(&c->d, d); /* the tables and the episode count; the run starts anew */
    kind_restored(&c->d);
    c->cb.freeMemory(d);
    return 0;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = checked(comp, "fmi2ExitInitializationMode", BIT(S_INITIALIZATION));
    if (c == NULL) return fmi2Error;
    if (c->tables_in[0] != 0 && read_tables(c) != 0) {
        c->state = S_ERROR;
        return fmi2Error;
    }
    kind_begin(c);
    c->state = S_STEPPING;
    return fmi2OK;
}

/* Write the tables file: to a temporary name first, renamed over the target (never half-written). */
static int write_tables(Instance *c) {
    char tmp[PATH_MAX_ + 8], msg[PATH_MAX_ + 80];
    FILE *f;
    int ok;
    snprintf(tmp, sizeof tmp, "%s.part", c->tables_out);
    f = fopen(tmp, "wb");
    if (f == NULL) {
        snprintf(msg, sizeof msg, "tables_out %s: cannot be written", c->tables_out);
        logf_(c, fmi2Error, msg);
        return -1;
    }
    ok = fwrite(&c->d, 1, sizeof c->d, f) == sizeof c->d;
    ok = (fclose(f) == 0) && ok;
    if (!ok || rename(tmp, c->tables_out) != 0) {
        remove(tmp);
        snprintf(msg, sizeof msg, "tables_out %s: cannot be written", c->tables_out);
        logf_(c, fmi2Error, msg);
        return -1;
    }
    return 0;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    Instance *c = checked(comp, "fmi2Terminate", BIT(S_STEPPING) | BIT(S_ERROR));
    if (c == NULL) return fmi2Error;
    c->state = S_TERMINATED;
    if (c->tables_out[0] != 0 && !c->written && write_tables(c) != 0) return fmi2Error;
    c->written = 1;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    Instance *c = checked(comp, "fmi2Reset", ANY);
    if (c == NULL) return fmi2Error;
    if (fresh(c) != 0) return fmi2Error;
    memset(&c->in, 0, sizeof c->in);
    c->tables_in[0] = c->tables_out[0] = 0;
    c->written = 0;
    c->state = S_INSTANTIATED;
    return fmi2OK;
}

static int bad_refs(Instance *c, const char *fn, const fmi2ValueReference vr[], size_t nvr, const void *values) {
    if (nvr > 0 && (vr == NULL || values == NULL)) {
        char msg[128];
        snprintf(msg, sizeof msg, "%s: NULL value references or values", fn);
        logf_(c, fmi2Error, msg);
        return 1;
    }
    return 0;
}

static fmi2Status bad_vr(Instance *c, const char *fn, fmi2ValueReference vr) {
    char msg[160];
    snprintf(msg, sizeof msg, "%s: value reference %u is not a variable of this type and causality", fn, vr);
    logf_(c, fmi2Error, msg);
    return fmi2Error;
}

/* fmi2SetString of the tables paths (vr_in, vr_out: their value references) */
SHELL_MAY_BE_UNUSED static fmi2Status set_paths(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[],
                            fmi2ValueReference vr_in, fmi2ValueReference vr_out) {
    Instance *c = checked(comp, "fmi2SetString", FIXED);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2SetString", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] != vr_in && vr[i] != vr_out) return bad_vr(c, "fmi2SetString", vr[i]);
        if (value[i] == NULL || strlen(value[i]) >= PATH_MAX_) {
            logf_(c, fmi2Error, "fmi2SetString: tables_in / tables_out: expected a path of fewer than 1024 bytes");
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; ++i) strcpy(vr[i] == vr_in ? c->tables_in : c->tables_out, value[i]);
    return fmi2OK;
}

SHELL_MAY_BE_UNUSED static fmi2Status get_paths(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[],
                            fmi2ValueReference vr_in, fmi2ValueReference vr_out) {
    Instance *c = checked(comp, "fmi2GetString", ANY);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2GetString", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == vr_in) value[i] = c->tables_in;
        else if (vr[i] == vr_out) value[i] = c->tables_out;
        else return bad_vr(c, "fmi2GetString", vr[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *c = checked(comp, "fmi2DoStep", BIT(S_STEPPING));
    int was_done;
    (void)currentCommunicationPoint;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (c == NULL) return fmi2Error;
    if (!(communicationStepSize > 0.0)) {
        logf_(c, fmi2Error, "fmi2DoStep: communicationStepSize must be > 0");
        return fmi2Error;
    }
    was_done = c->d.ep.done;
    kind_period(c);
    if (!c->d.ep.done) {
        c->written = 0; /* the tables changed */
    } else if (!was_done) { /* the episode ended in this step: its tables, once */
        if (c->tables_out[0] != 0 && write_tables(c) != 0) return fmi2Error;
        c->written = 1;
    }
    return fmi2OK;
}

/* -- FMU states: the whole Dynamic part -------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *s) {
    Instance *c = checked(comp, "fmi2GetFMUstate", ANY);
    Dynamic *d;
    if (c == NULL || s == NULL) return fmi2Error;
    d = (*s != NULL && aj_registry_has(AJ_REG_STATE, *s)) ? (Dynamic *)*s : NULL;
    if (d != NULL && d->kind_magic != KIND_MAGIC) d = NULL; /* another kind's: not overwritten */
    if (d == NULL) { /* a new state (a pointer the registry does not know is never reused) */
        d = (Dynamic *)c->cb.allocateMemory(1, sizeof(Dynamic));
        if (d == NULL) return fmi2Error;
        if (aj_registry_add(AJ_REG_STATE, d) != 0) {
            c->cb.freeMemory(d);
            logf_(c, fmi2Error, "fmi2GetFMUstate: too many FMU states alive");
            return fmi2Error;
        }
    }
    memcpy(d, &c->d, sizeof *d);
    *s = d;
    return fmi2OK;
}

static const Dynamic *own_state(fmi2FMUstate s) {
    return (s != NULL && aj_registry_has(AJ_REG_STATE, s) && fits((const Dynamic *)s)) ? (const Dynamic *)s : NULL;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate s) {
    Instance *c = checked(comp, "fmi2SetFMUstate", ANY);
    const Dynamic *d = own_state(s);
    if (c == NULL) return fmi2Error;
    if (d == NULL) {
        logf_(c, fmi2Error, "fmi2SetFMUstate: not an FMU state of this FMU");
        return fmi2Error;
    }
    memcpy(&c->d, d, sizeof c->d);
    kind_restored(&c->d);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *s) {
    Instance *c = checked(comp, "fmi2FreeFMUstate", ANY);
    if (c == NULL || s == NULL) return fmi2Error;
    if (*s == NULL) return fmi2OK;
    if (own_state(*s) == NULL) {
        logf_(c, fmi2Error, "fmi2FreeFMUstate: not an FMU state of this FMU");
        return fmi2Error;
    }
    aj_registry_remove(AJ_REG_STATE, *s);
    c->cb.freeMemory(*s);
    *s = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate s, size_t *n) {
    Instance *c = checked(comp, "fmi2SerializedFMUstateSize", ANY);
    if (c == NULL || n == NULL || own_state(s) == NULL) return fmi2Error;
    *n = sizeof(Dynamic);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    Instance *c = checked(comp, "fmi2SerializeFMUstate", ANY);
    if (c == NULL || b == NULL || own_state(s) == NULL) return fmi2Error;
    if (n < sizeof(Dynamic)) {
        logf_(c, fmi2Error, "fmi2SerializeFMUstate: the buffer is smaller than fmi2SerializedFMUstateSize");
        return fmi2Error;
    }
    memcpy(b, s, sizeof(Dynamic));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    Instance *c = checked(comp, "fmi2DeSerializeFMUstate", ANY);
    Dynamic *d;
    if (c == NULL || b == NULL || s == NULL) return fmi2Error;
    if (n != sizeof(Dynamic)) {
        logf_(c, fmi2Error, "fmi2DeSerializeFMUstate: not a serialized state of this FMU (its size)");
        return fmi2Error;
    }
    d = (Dynamic *)c->cb.allocateMemory(1, sizeof(Dynamic));
    if (d == NULL) return fmi2Error;
    memcpy(d, b, sizeof *d);
    if (!fits(d)) {
        c->cb.freeMemory(d);
        logf_(c, fmi2Error, "fmi2DeSerializeFMUstate: not a serialized state of this FMU (its header)");
        return fmi2Error;
    }
    if (aj_registry_add(AJ_REG_STATE, d) != 0) {
        c->cb.freeMemory(d);
        return fmi2Error;
    }
    *s = d;
    return fmi2OK;
}

/* -- what these FMUs do not do ------------------------------------------------------------------ */

static fmi2Status unsupported(fmi2Component comp, const char *fn) {
    Instance *c = checked(comp, fn, ANY);
    if (c != NULL) {
        char msg[128];
        snprintf(msg, sizeof msg, "%s: not supported by this FMU", fn);
        logf_(c, fmi2Error, msg);
    }
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[])
{ (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz; return unsupported(c, "fmi2GetDirectionalDerivative"); }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{ (void)vr; (void)nvr; (void)order; (void)value; return unsupported(c, "fmi2SetRealInputDerivatives"); }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{ (void)vr; (void)nvr; (void)order; (void)value; return unsupported(c, "fmi2GetRealOutputDerivatives"); }
fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v)
{ (void)s; (void)v; return unsupported(c, "fmi2GetStatus"); }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v)
{ (void)s; (void)v; return unsupported(c, "fmi2GetRealStatus"); }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v)
{ (void)s; (void)v; return unsupported(c, "fmi2GetIntegerStatus"); }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v)
{ (void)s; (void)v; return unsupported(c, "fmi2GetBooleanStatus"); }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v)
{ (void)s; (void)v; return unsupported(c, "fmi2GetStringStatus"); }

#endif
