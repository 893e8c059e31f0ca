/*
 * The FMI 2.0 co-simulation wrapper of AirJet's learning cells: the whole surface's cells in one
 * controller FMU, whose tables learn during the co-simulation (airjet export --as fmu --learning).
 *
 * One simulation run is one learning episode of the conveying-local task.  Each fmi2DoStep(t, h)
 * takes the inputs set before it (the plant's detectors sensor[j] and its position x, y, m) and
 * holds the command it computes as the output valve[i] for the next period: in a master that
 * exchanges values between steps (Jacobi: libcosim, fmpy's SSP runner), the plant applies over
 * period k the command of the sample at t_(k-1), AirJet's command_delay = 1.  Step by step:
 *
 *   step 0      the inputs are not a sample (masters differ on what they pass first): nothing;
 *   step 1      if the position has left the surface, the episode is over; else every cell's
 *               first call (AJ_CELL_START) on its detector bits;
 *   step k > 1  the reward of the period that ended (eq. 13 of the paper, from x and y) and the
 *               episode's end (the centre left the surface: terminal; max_periods periods: the
 *               time limit), then every cell's period call (learning_cell.h): it learns the period
 *               that ended and, unless the episode ended, chooses its next command.
 *
 * After the end the valves stay closed and nothing changes; the output `done` says so.
 * The tables outlive the run in two ways: the FMU state (fmi2GetFMUstate / fmi2SerializeFMUstate:
 * every cell's tables, settings and episode count, and the run's step), and the string parameters
 * tables_in (read when initialization ends) and tables_out (written when the episode ends, or at
 * fmi2Terminate if it has not), files of the same serialized state, so that any master can run
 * episode after episode, each a run of its own.
 *
 * Every call checks its instance and its arguments; a bad call gets fmi2Error and a log
 * message, never a crash.
 */
#include "fmi2Functions.h"

#include "airjet_cell.h"
#include "airjet_learning_config.h"
#include "airjet_learning_fmu.h"
#include "learning_cell.h"
#include "registry.h"

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#define N_DET AIRJET_LEARNING_N_DETECTORS
#define N_CELLS AIRJET_LEARNING_N_CELLS
#define VR_X 0u
#define VR_Y 1u
#define VR_REWARD 2u
#define VR_SENSOR0 3u
#define VR_DONE (VR_SENSOR0 + N_DET)
#define VR_LEARNING (VR_DONE + 1u)
#define VR_VALVE0 (VR_LEARNING + 1u)
#define VR_SEED (VR_VALVE0 + N_CELLS)
#define VR_MAX_PERIODS (VR_SEED + 1u)
#define VR_EPISODE (VR_MAX_PERIODS + 1u)
#define VR_TABLES_IN (VR_EPISODE + 1u)
#define VR_TABLES_OUT (VR_TABLES_IN + 1u)
#define PATH_MAX_ 1024

#define MAGIC 0x414c524eu       /* "ALRN" */
#define STATE_MAGIC 0x414c5354u /* "ALST" */
#define STATE_VERSION 1u

typedef enum { S_INSTANTIATED, S_INITIALIZATION, S_STEPPING, S_TERMINATED, S_ERROR } RunState;
#define BIT(s) (1u << (s))

/* What the FMU state and the tables files hold: everything that changes during a run. */
typedef struct {
    uint32_t magic, version, n_cells, cell_bytes; /* a check of the layout (this build's) */
    int32_t seed, learning, max_periods;
    int32_t episode;   /* this run's episode number (-1: none started yet) */
    int64_t steps;     /* fmi2DoStep calls of this run */
    int32_t started, done;
    double reward;     /* the last period's reward */
    int8_t valves[N_CELLS];
    AjLearningCell cells[N_CELLS];
} Dynamic;

typedef struct {
    unsigned magic;
    fmi2CallbackFunctions cb;
    char name[64];
    int logging;
    RunState state;
    double x, y;                  /* inputs, m */
    uint8_t sensor[N_DET];        /* inputs */
    char tables_in[PATH_MAX_], tables_out[PATH_MAX_];
    int written; /* tables_out holds the tables as they are */
    Dynamic d;
} Instance;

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
    if (!aj_registry_has(AJ_REG_INSTANCE, comp) || c->magic != MAGIC) return NULL; /* looked up before it is read */
    if (!(allowed & BIT(c->state))) {
        char msg[160];
        snprintf(msg, sizeof msg, "%s: not allowed in state %s", fn, state_name(c->state));
        logf_(c, fmi2Error, msg);
        return NULL;
    }
    return c;
}

#define ANY 0x1fu
#define BEFORE_INIT BIT(S_INSTANTIATED)
#define SETTABLE (BIT(S_INSTANTIATED) | BIT(S_INITIALIZATION) | BIT(S_STEPPING))
#define FIXED (BIT(S_INSTANTIATED) | BIT(S_INITIALIZATION)) /* when a fixed parameter may be set */

/* Fresh cells and a run that has not begun (the parameters at their start values). */
static int fresh(Instance *c) {
    static const uint64_t no_words[1] = {0};
    uint32_t i;
    memset(&c->d, 0, sizeof c->d);
    c->d.magic = STATE_MAGIC, c->d.version = STATE_VERSION, c->d.n_cells = N_CELLS;
    c->d.cell_bytes = (uint32_t)sizeof(AjLearningCell);
    c->d.seed = AIRJET_LEARNING_SEED, c->d.learning = 1, c->d.max_periods = AIRJET_LEARNING_MAX_PERIODS;
    c->d.episode = -1;
    for (i = 0; i < N_CELLS; i++)
        if (airjet_learning_setup(&c->d.cells[i], i, 1, no_words, 0) != 0) return -1;
    return 0;
}

/* The settings the parameters give, into every cell (before the run's first call). */
static void apply_parameters(Instance *c) {
    uint32_t i;
    for (i = 0; i < N_CELLS; i++) {
        c->d.cells[i].key_words[0] = (uint64_t)(uint32_t)c->d.seed;
        c->d.cells[i].n_key_words = 1;
        c->d.cells[i].learning = c->d.learning != 0;
    }
}

/* Cells copied in from a state or a file point at this build's rule (a pointer from another process is no
 * address here). */
static void point_at_rule(Dynamic *d) {
    uint32_t i;
    for (i = 0; i < N_CELLS; i++) d->cells[i].rule = &airjet_learning_rule;
}

/* Check a serialized state (or tables file) for this build; 0 if it fits. */
static int state_fits(const Dynamic *d) {
    return d->magic == STATE_MAGIC && d->version == STATE_VERSION && d->n_cells == N_CELLS &&
           d->cell_bytes == (uint32_t)sizeof(AjLearningCell);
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
    if (fmuType != fmi2CoSimulation || fmuGUID == NULL || strcmp(fmuGUID, AIRJET_LEARNING_GUID) != 0) {
        if (functions->logger != NULL)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "?", fmi2Error,
                              "logStatusError", "fmi2Instantiate: expected fmi2CoSimulation and GUID %s",
                              AIRJET_LEARNING_GUID);
        return NULL;
    }
    c = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (c == NULL) return NULL;
    if (aj_registry_add(AJ_REG_INSTANCE, c) != 0) {
        functions->freeMemory(c);
        return NULL;
    }
    memset(c, 0, sizeof *c);
    c->magic = MAGIC;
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

/* Read a tables file (a serialized state) into the cells; 0, or -1 with a log message. */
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
    if (n != sizeof *d || fread(&extra, 1, 1, f) != 0 || !state_fits(d)) {
        snprintf(msg, sizeof msg, "tables_in %s: not a tables file of this FMU (%lu bytes read, expected %lu)",
                 c->tables_in, (unsigned long)n, (unsigned long)sizeof *d);
        logf_(c, fmi2Error, msg);
        fclose(f);
        c->cb.freeMemory(d);
        return -1;
    }
    fclose(f);
    memcpy(c->d.cells, d->cells, sizeof c->d.cells); /* the tables and the episode count; the run starts anew */
    point_at_rule(&c->d);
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
    apply_parameters(c);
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
    c->x = c->y = 0.0;
    memset(c->sensor, 0, sizeof c->sensor);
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

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *c = checked(comp, "fmi2GetReal", ANY);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2GetReal", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_X) value[i] = c->x;
        else if (vr[i] == VR_Y) value[i] = c->y;
        else if (vr[i] == VR_REWARD) value[i] = c->d.reward;
        else return bad_vr(c, "fmi2GetReal", vr[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    Instance *c = checked(comp, "fmi2GetInteger", ANY);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2GetInteger", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= VR_VALVE0 && vr[i] - VR_VALVE0 < N_CELLS) value[i] = c->d.valves[vr[i] - VR_VALVE0];
        else if (vr[i] == VR_SEED) value[i] = c->d.seed;
        else if (vr[i] == VR_MAX_PERIODS) value[i] = c->d.max_periods;
        else if (vr[i] == VR_EPISODE) value[i] = c->d.episode;
        else return bad_vr(c, "fmi2GetInteger", vr[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Instance *c = checked(comp, "fmi2GetBoolean", ANY);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2GetBoolean", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= VR_SENSOR0 && vr[i] - VR_SENSOR0 < N_DET) value[i] = c->sensor[vr[i] - VR_SENSOR0];
        else if (vr[i] == VR_DONE) value[i] = c->d.done ? fmi2True : fmi2False;
        else if (vr[i] == VR_LEARNING) value[i] = c->d.learning ? fmi2True : fmi2False;
        else return bad_vr(c, "fmi2GetBoolean", vr[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    Instance *c = checked(comp, "fmi2GetString", ANY);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2GetString", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_TABLES_IN) value[i] = c->tables_in;
        else if (vr[i] == VR_TABLES_OUT) value[i] = c->tables_out;
        else return bad_vr(c, "fmi2GetString", vr[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *c = checked(comp, "fmi2SetReal", SETTABLE);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2SetReal", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i)
        if (vr[i] != VR_X && vr[i] != VR_Y) return bad_vr(c, "fmi2SetReal", vr[i]);
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_X) c->x = value[i];
        else c->y = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    Instance *c = checked(comp, "fmi2SetInteger", SETTABLE);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2SetInteger", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] != VR_SEED && vr[i] != VR_MAX_PERIODS) return bad_vr(c, "fmi2SetInteger", vr[i]);
        if (!(FIXED & BIT(c->state))) {
            logf_(c, fmi2Error, "fmi2SetInteger: seed and max_periods are fixed parameters: set them before "
                                "initialization ends");
            return fmi2Error;
        }
        if ((vr[i] == VR_SEED && value[i] < 0) || (vr[i] == VR_MAX_PERIODS && value[i] < 1)) {
            logf_(c, fmi2Error, "fmi2SetInteger: seed must be >= 0 and max_periods >= 1");
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_SEED) c->d.seed = value[i];
        else c->d.max_periods = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Instance *c = checked(comp, "fmi2SetBoolean", SETTABLE);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2SetBoolean", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        const int sensor = vr[i] >= VR_SENSOR0 && vr[i] - VR_SENSOR0 < N_DET;
        if (!sensor && vr[i] != VR_LEARNING) return bad_vr(c, "fmi2SetBoolean", vr[i]);
        if (!sensor && !(FIXED & BIT(c->state))) {
            logf_(c, fmi2Error, "fmi2SetBoolean: learning is a fixed parameter: set it before initialization ends");
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_LEARNING) c->d.learning = value[i] ? 1 : 0;
        else c->sensor[vr[i] - VR_SENSOR0] = value[i] ? 1u : 0u;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    Instance *c = checked(comp, "fmi2SetString", FIXED);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2SetString", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] != VR_TABLES_IN && vr[i] != VR_TABLES_OUT) return bad_vr(c, "fmi2SetString", vr[i]);
        if (value[i] == NULL || strlen(value[i]) >= PATH_MAX_) {
            logf_(c, fmi2Error, "fmi2SetString: tables_in / tables_out: expected a path of fewer than 1024 bytes");
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; ++i) strcpy(vr[i] == VR_TABLES_IN ? c->tables_in : c->tables_out, value[i]);
    return fmi2OK;
}

/* -- one period ---------------------------------------------------------------------------- */

/* Conveying's reward, eq. (13), and end, of the centre at (x, y), mm (co_sim.core.tasks.Conveying) */
static double reward_of(double x, double y) {
    if (y >= AIRJET_AREA_Y1) {
        const double d = x - AIRJET_X_TARGET;
        return 10.0 * exp(-(d * d) / 2.0);
    }
    return (x < AIRJET_AREA_X0 || x > AIRJET_AREA_X1 || y < AIRJET_AREA_Y0) ? -3.0 : 0.0;
}

static int left_the_surface(double x, double y) {
    return !(AIRJET_AREA_X0 <= x && x <= AIRJET_AREA_X1 && AIRJET_AREA_Y0 <= y && y <= AIRJET_AREA_Y1);
}

static void period(Instance *c) {
    Dynamic *d = &c->d;
    const double x = c->x * 1e3, y = c->y * 1e3; /* the plant's outputs in the task's units, mm */
    uint8_t flags = 0;
    uint32_t i;
    d->steps += 1;
    if (d->steps == 1 || d->done) return; /* the first step's inputs are no sample */
    if (!d->started) {
        if (left_the_surface(x, y) || d->steps - 1 >= (int64_t)d->max_periods) { /* ended before any cell acted */
            d->done = 1;
            return;
        }
        flags = AJ_CELL_START;
        d->started = 1;
        d->episode = (int32_t)d->cells[0].episode;
        d->reward = 0.0;
    } else {
        const int terminal = left_the_surface(x, y);
        const int limit = !terminal && d->steps - 1 >= (int64_t)d->max_periods;
        d->reward = reward_of(x, y);
        if (terminal || limit) {
            flags = (uint8_t)(AJ_CELL_END | (terminal ? AJ_CELL_TERMINAL : 0));
            d->done = 1;
        }
    }
    for (i = 0; i < N_CELLS; i++) {
        const uint8_t bits = airjet_cell_observation(AIRJET_LEARNING_VIEW[i], c->sensor);
        d->valves[i] = aj_learning_cell_period(&d->cells[i], bits, d->reward, flags);
    }
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *c = checked(comp, "fmi2DoStep", BIT(S_STEPPING));
    (void)currentCommunicationPoint;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (c == NULL) return fmi2Error;
    if (!(communicationStepSize > 0.0)) {
        logf_(c, fmi2Error, "fmi2DoStep: communicationStepSize must be > 0");
        return fmi2Error;
    }
    {
        const int was_done = c->d.done;
        period(c);
        if (!c->d.done) {
            c->written = 0; /* the tables changed */
        } else if (!was_done) { /* the episode ended in this step: its tables, once */
            if (c->tables_out[0] != 0 && write_tables(c) != 0) return fmi2Error;
            c->written = 1;
        }
    }
    return fmi2OK;
}

/* -- FMU states: the whole Dynamic part -------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *s) {
    Instance *c = checked(comp, "fmi2GetFMUstate", ANY);
    Dynamic *d;
    if (c == NULL || s == NULL) return fmi2Error;
    d = (*s != NULL && aj_registry_has(AJ_REG_STATE, *s)) ? (Dynamic *)*s : NULL;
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

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate s) {
    Instance *c = checked(comp, "fmi2SetFMUstate", ANY);
    if (c == NULL) return fmi2Error;
    if (s == NULL || !aj_registry_has(AJ_REG_STATE, s) || !state_fits((const Dynamic *)s)) {
        logf_(c, fmi2Error, "fmi2SetFMUstate: not an FMU state of this FMU");
        return fmi2Error;
    }
    memcpy(&c->d, s, sizeof c->d);
    point_at_rule(&c->d);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *s) {
    Instance *c = checked(comp, "fmi2FreeFMUstate", ANY);
    if (c == NULL || s == NULL) return fmi2Error;
    if (*s == NULL) return fmi2OK;
    if (!aj_registry_has(AJ_REG_STATE, *s)) {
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
    if (c == NULL || n == NULL || s == NULL || !aj_registry_has(AJ_REG_STATE, s)) return fmi2Error;
    *n = sizeof(Dynamic);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    Instance *c = checked(comp, "fmi2SerializeFMUstate", ANY);
    if (c == NULL || s == NULL || b == NULL || !aj_registry_has(AJ_REG_STATE, s)) return fmi2Error;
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
    if (!state_fits(d)) {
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

/* -- what this FMU does not do ------------------------------------------------------------------ */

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
