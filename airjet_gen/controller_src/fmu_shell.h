/*
 * The one instance layer of every FMU AirJet exports (the controller FMUs; the learning FMUs: the
 * surface's cells, one cell, the reward), whatever its FMI version: the instance, its state machine and
 * checks, the sampling of each step, the values through a table of variables, the FMU states' blob and
 * the tables files.  fmi2_shell.h and fmi3_shell.h put the FMI 2.0 and 3.0 functions over it.
 *
 * A kind's file defines, before it includes the FMI shell:
 *
 *   KIND_GUID, KIND_MAGIC        its instantiation token (GUID) and the instance's magic word;
 *   KIND_PERIOD                  its sample period T, s (the plant FMU's);
 *   Dynamic                      what changes during a run: FMU states and tables files hold it whole;
 *                                it begins with DYNAMIC_HEADER (fmi2_shell_state.h) and has `AjEpisode ep`;
 *   Inputs                       the inputs the master sets (not in the FMU state);
 *
 * and after it these hooks:
 *
 *   kind_fresh(Dynamic *)        a fresh run and fresh tables (0, or -1);
 *   kind_begin(Instance *)       the parameters into the run, when initialization ends;
 *   kind_period(Instance *)      one period: NULL, or why it failed (the instance then in Error);
 *   kind_fits(const Dynamic *)   a state or a tables file of this build;
 *   kind_take_tables(Dynamic *into, const Dynamic *file)   the tables of a file, the run kept;
 *   kind_restored(Dynamic *)     after a state was copied in (pointers of this process);
 *   kind_vars(size_t *n)         its variables' table (ShellVar: name, type, when settable, where
 *                                in the Instance, range), in the order of their value references
 *                                (SHELL_TIME, FMI 3.0's independent time, where the kind has it);
 *
 * The FMI shells' value functions of every type read and write through that table: one
 * description a variable for both FMI versions.  Every call checks its instance and its
 * arguments; a bad call gets an error status and a log message, never a crash.
 * The API shell defines shell_log, shell_alloc and shell_free (its callbacks, or the C library's).
 */
#ifndef AIRJET_FMU_SHELL_H
#define AIRJET_FMU_SHELL_H

#include "fmi2_shell_state.h"
#include "registry.h"

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#define PATH_MAX_ 1024

/* the statuses, in FMI 2.0's and 3.0's order */
enum { SHELL_OK = 0, SHELL_WARNING = 1, SHELL_ERROR = 3 };

typedef enum { S_INSTANTIATED, S_INITIALIZATION, S_STEPPING, S_TERMINATED, S_ERROR } RunState;
#define BIT(s) (1u << (s))
#define ANY 0x1fu
#define BEFORE_INIT BIT(S_INSTANTIATED)
#define SETTABLE (BIT(S_INSTANTIATED) | BIT(S_INITIALIZATION) | BIT(S_STEPPING))
#define FIXED (BIT(S_INSTANTIATED) | BIT(S_INITIALIZATION)) /* when a fixed parameter may be set */

typedef struct {
    unsigned magic;
    SHELL_CALLBACKS /* the API shell's: its callbacks and environment */
    char name[64];
    int logging;
    RunState state;
    double t0; /* the experiment's start: the sample instants are t0 + k KIND_PERIOD */
    Inputs in;
    char tables_in[PATH_MAX_], tables_out[PATH_MAX_];
    int written; /* tables_out holds the tables as they are */
    Dynamic d;
} Instance;

/* -- the variables: one table a kind, read by the value functions of both FMI versions ---------------------- */

/* a variable's type: FMI 3.0's names (FMI 2.0: Real, Integer, Integer, Boolean, String) */
enum { V_FLOAT64, V_INT32, V_INT8, V_BOOLEAN, V_STRING };

typedef struct {
    const char *name;
    unsigned char type;     /* V_* */
    unsigned char settable; /* the states it may be set in: 0 an output, SETTABLE an input, FIXED a parameter */
    unsigned short count;   /* its elements: one FMI 3.0 array, or FMI 2.0's count scalars, references in a row */
    size_t offset, size;    /* element 0 in the Instance; one element's bytes (a String: its buffer's) */
    long min, max;          /* an Int32's range, checked on set */
} ShellVar;

/* A variable at `member` of the Instance, or an array of n elements from member[0].  The table's order is the
 * order of the value references: FMI 3.0's reference is a variable's index, FMI 2.0's counts the elements before
 * it; FMI 3.0's independent time comes after the last. */
#define VAR(name, type, settable, member, min, max)                                                                \
    { name, type, settable, 1, offsetof(Instance, member), sizeof(((Instance *)0)->member), min, max }
#define VAR_ARRAY(name, type, settable, member, n)                                                                 \
    { name, type, settable, n, offsetof(Instance, member[0]), sizeof(((Instance *)0)->member[0]), 0, 0 }
#define INT_MAX_ 2147483647L
/* kind_vars over a kind's table */
#define KIND_TABLE(table)                                                                                          \
    static const ShellVar *kind_vars(size_t *n) {                                                                   \
        *n = sizeof table / sizeof table[0];                                                                        \
        return table;                                                                                               \
    }

static void shell_log(Instance *c, int status, const char *message);
static void *shell_alloc(Instance *c, size_t bytes); /* zeroed */
static void shell_free(Instance *c, void *p);

static int kind_fresh(Dynamic *d);
static void kind_begin(Instance *c);
static const char *kind_period(Instance *c);
static int kind_fits(const Dynamic *d);
static void kind_take_tables(Dynamic *into, const Dynamic *file);
static void kind_restored(Dynamic *d);
static const ShellVar *kind_vars(size_t *n); /* the table, and its length */

/* The plant's rule (fmu_build/src/instance.c, aj_log): FMI 2.0 logs errors and warnings even with logging off
 * (they are not debug output, 2.1.3); FMI 3.0 logs nothing then (2.3.1: "any logging is disabled").  The shell
 * says which (SHELL_LOGS_ERRORS_WHEN_OFF); the status codes report the errors either way. */
static void logf_(Instance *c, int status, const char *message) {
    if (c != NULL && (c->logging || (SHELL_LOGS_ERRORS_WHEN_OFF && status >= SHELL_WARNING)))
        shell_log(c, status, message);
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

static Instance *checked(void *comp, const char *fn, unsigned allowed) {
    Instance *c = (Instance *)comp;
    if (!aj_registry_has(AJ_REG_INSTANCE, comp) || c->magic != KIND_MAGIC) return NULL; /* looked up before read */
    if (!(allowed & BIT(c->state))) {
        char msg[160];
        snprintf(msg, sizeof msg, "%s: not allowed in state %s", fn, state_name(c->state));
        logf_(c, SHELL_ERROR, msg);
        return NULL;
    }
    return c;
}

static void dynamic_header(Dynamic *d) {
    d->magic = STATE_MAGIC, d->version = STATE_VERSION, d->kind_magic = KIND_MAGIC, d->bytes = (uint32_t)sizeof *d;
}

static int fits(const Dynamic *d) {
    return d->magic == STATE_MAGIC && d->version == STATE_VERSION && d->kind_magic == KIND_MAGIC &&
           d->bytes == (uint32_t)sizeof *d && d->mode <= (uint32_t)S_ERROR && kind_fits(d);
}

/* Fresh tables and a run that has not begun (the header, then the kind's). */
static int instance_fresh(Instance *c) {
    memset(&c->d, 0, sizeof c->d);
    dynamic_header(&c->d);
    return kind_fresh(&c->d);
}

/* Read a tables file (a serialized state) into the tables; 0, or -1 with a log message. */
static int read_tables(Instance *c) {
    Dynamic *d = (Dynamic *)shell_alloc(c, sizeof(Dynamic));
    FILE *f;
    size_t n;
    char extra;
    char msg[PATH_MAX_ + 160];
    if (d == NULL) {
        logf_(c, SHELL_ERROR, "tables_in: out of memory");
        return -1;
    }
    f = fopen(c->tables_in, "rb");
    if (f == NULL) {
        snprintf(msg, sizeof msg, "tables_in %s: cannot be opened", c->tables_in);
        logf_(c, SHELL_ERROR, msg);
        shell_free(c, d);
        return -1;
    }
    n = fread(d, 1, sizeof *d, f);
    if (n != sizeof *d || fread(&extra, 1, 1, f) != 0 || !fits(d)) {
        snprintf(msg, sizeof msg, "tables_in %s: not a tables file of this FMU (%lu bytes read, expected %lu)",
                 c->tables_in, (unsigned long)n, (unsigned long)sizeof *d);
        logf_(c, SHELL_ERROR, msg);
        fclose(f);
        shell_free(c, d);
        return -1;
    }
    fclose(f);
    kind_take_tables(&c->d, d); /* the tables and the episode count; the run starts anew */
    kind_restored(&c->d);
    shell_free(c, d);
    return 0;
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
        logf_(c, SHELL_ERROR, msg);
        return -1;
    }
    ok = fwrite(&c->d, 1, sizeof c->d, f) == sizeof c->d;
    ok = (fclose(f) == 0) && ok;
    if (!ok || rename(tmp, c->tables_out) != 0) {
        remove(tmp);
        snprintf(msg, sizeof msg, "tables_out %s: cannot be written", c->tables_out);
        logf_(c, SHELL_ERROR, msg);
        return -1;
    }
    return 0;
}

/* -- the transitions, for either FMI version -------------------------------------------------- */

static int shell_exit_initialization(Instance *c) {
    if (c->tables_in[0] != 0 && read_tables(c) != 0) {
        c->state = S_ERROR;
        return SHELL_ERROR;
    }
    kind_begin(c);
    c->state = S_STEPPING;
    return SHELL_OK;
}

static int shell_terminate(Instance *c) {
    c->state = S_TERMINATED;
    if (c->tables_out[0] != 0 && !c->written && write_tables(c) != 0) return SHELL_ERROR;
    c->written = 1;
    return SHELL_OK;
}

static int shell_reset(Instance *c) {
    if (instance_fresh(c) != 0) return SHELL_ERROR;
    memset(&c->in, 0, sizeof c->in);
    c->tables_in[0] = c->tables_out[0] = 0;
    c->written = 0;
    c->t0 = 0.0;
    c->state = S_INSTANTIATED;
    return SHELL_OK;
}

/* A sampled system: its period is time, not a call.  The sample instants are t_k = t0 + k T (T, the plant FMU's
 * period, KIND_PERIOD).  A step from t over h runs one period at each instant in [t, t + h), in order,
 * with the inputs as the master set them at t (held between communication points): none when it ends before the
 * next instant, so a step cut off the grid holds the outputs, and learning happens once per period, never per call.
 * An instant within 1e-9 T of a communication point counts as on it (the masters' clocks round). */
#define SHELL_MAX_INSTANTS 1000000L /* per step: a longer one is refused, not run for hours */

static long instants_before(const Instance *c, double t) {
    return (long)ceil((t - c->t0) / KIND_PERIOD - 1e-9);
}

static int shell_step(Instance *c, double t, double h) {
    if (!(h > 0.0) || !isfinite(t) || !isfinite(t + h)) {
        logf_(c, SHELL_ERROR, "DoStep: communicationStepSize must be > 0 (and the step's time finite)");
        return SHELL_ERROR;
    }
    const double first = (t - c->t0) / KIND_PERIOD, last = (t + h - c->t0) / KIND_PERIOD;
    if (!(fabs(first) < 1e15 && fabs(last) < 1e15) || last - first > (double)SHELL_MAX_INSTANTS + 1) {
        char msg[200];
        snprintf(msg, sizeof msg, "DoStep: a step from t = %g s by %g s crosses more than %ld sample instants of "
                 "%g s; step at most %g s at a time", t, h, SHELL_MAX_INSTANTS, KIND_PERIOD,
                 SHELL_MAX_INSTANTS * KIND_PERIOD);
        logf_(c, SHELL_ERROR, msg);
        return SHELL_ERROR;
    }
    for (long k = instants_before(c, t), end = instants_before(c, t + h); k < end; k++) {
        const int was_done = c->d.ep.done;
        const char *failed = kind_period(c);
        if (failed != NULL) {
            char msg[200];
            snprintf(msg, sizeof msg, "DoStep: %s", failed);
            logf_(c, SHELL_ERROR, msg);
            c->state = S_ERROR;
            return SHELL_ERROR;
        }
        if (!c->d.ep.done) {
            c->written = 0; /* the tables changed */
        } else if (!was_done) { /* the episode ended in this period: its tables, once */
            if (c->tables_out[0] != 0 && write_tables(c) != 0) return SHELL_ERROR;
            c->written = 1;
        }
    }
    return SHELL_OK;
}

static int bad_refs(Instance *c, const char *fn, const void *vr, size_t nvr, const void *values) {
    if (nvr > 0 && (vr == NULL || values == NULL)) {
        char msg[128];
        snprintf(msg, sizeof msg, "%s: NULL value references or values", fn);
        logf_(c, SHELL_ERROR, msg);
        return 1;
    }
    return 0;
}

static int bad_vr(Instance *c, const char *fn, unsigned vr) {
    char msg[160];
    snprintf(msg, sizeof msg, "%s: value reference %u is not a variable of this type and causality", fn, vr);
    logf_(c, SHELL_ERROR, msg);
    return SHELL_ERROR;
}

/* One value on its way in or out of a variable, whatever its FMI version's C type. */
typedef union {
    double f;
    long i; /* Int32, Int8, Boolean (0 or 1) */
    const char *s;
} ShellValue;

static void *element_at(Instance *c, const ShellVar *v, size_t j) { return (char *)c + v->offset + j * v->size; }

static ShellValue var_get(Instance *c, const ShellVar *v, size_t j) {
    const void *p = element_at(c, v, j);
    ShellValue x;
    if (v->type == V_FLOAT64) x.f = *(const double *)p;
    else if (v->type == V_STRING) x.s = (const char *)p;
    else if (v->size == 4) x.i = *(const int32_t *)p;
    else x.i = v->type == V_INT8 ? (long)*(const int8_t *)p : (long)*(const uint8_t *)p;
    if (v->type == V_BOOLEAN) x.i = x.i != 0;
    return x;
}

static void var_put(Instance *c, const ShellVar *v, size_t j, ShellValue x) {
    void *p = element_at(c, v, j);
    if (v->type == V_FLOAT64) *(double *)p = x.f;
    else if (v->type == V_STRING) strcpy((char *)p, x.s);
    else if (v->size == 4) *(int32_t *)p = (int32_t)x.i;
    else if (v->type == V_INT8) *(int8_t *)p = (int8_t)x.i;
    else *(uint8_t *)p = (uint8_t)x.i;
}

/* Why `x` may not go into variable v now (a log message and SHELL_ERROR), or SHELL_OK. */
static int var_refuses(Instance *c, const char *fn, unsigned vr, const ShellVar *v, ShellValue x) {
    char msg[PATH_MAX_ + 200];
    msg[0] = 0;
    if (v->settable == 0)
        snprintf(msg, sizeof msg, "%s: %s (value reference %u) is an output", fn, v->name, vr);
    else if (!(v->settable & BIT(c->state)))
        snprintf(msg, sizeof msg, "%s: %s (value reference %u) is a fixed parameter: set it before initialization "
                 "ends", fn, v->name, vr);
    else if (v->type == V_STRING && (x.s == NULL || strlen(x.s) >= v->size))
        snprintf(msg, sizeof msg, "%s: %s: expected a path of fewer than %lu bytes", fn, v->name,
                 (unsigned long)v->size);
    else if (v->type == V_INT32 && (x.i < v->min || x.i > v->max))
        snprintf(msg, sizeof msg, "%s: %s = %ld is outside [%ld, %ld]", fn, v->name, x.i, v->min, v->max);
    if (msg[0] == 0) return SHELL_OK;
    logf_(c, SHELL_ERROR, msg);
    return SHELL_ERROR;
}

/* -- FMU states: the whole Dynamic part -------------------------------------------------------- */

static const Dynamic *own_state(const void *s) {
    return (s != NULL && aj_registry_has(AJ_REG_STATE, s) && fits((const Dynamic *)s)) ? (const Dynamic *)s : NULL;
}

static int state_get(Instance *c, const char *fn, void **s) {
    Dynamic *d = (*s != NULL && aj_registry_has(AJ_REG_STATE, *s)) ? (Dynamic *)*s : NULL;
    if (d != NULL && d->kind_magic != KIND_MAGIC) d = NULL; /* another kind's: not overwritten */
    if (d == NULL) { /* a new state (a pointer the registry does not know is never reused) */
        d = (Dynamic *)shell_alloc(c, sizeof(Dynamic));
        if (d == NULL) return SHELL_ERROR;
        if (aj_registry_add(AJ_REG_STATE, d) != 0) {
            char msg[96];
            shell_free(c, d);
            snprintf(msg, sizeof msg, "%s: too many FMU states alive", fn);
            logf_(c, SHELL_ERROR, msg);
            return SHELL_ERROR;
        }
    }
    memcpy(d, &c->d, sizeof *d);
    d->mode = (uint32_t)c->state; /* the FMU's mode: a restore puts it back there (FMI 2.0, 2.1.8) */
    *s = d;
    return SHELL_OK;
}

static int state_set(Instance *c, const char *fn, const void *s) {
    const Dynamic *d = own_state(s);
    if (d == NULL) {
        char msg[96];
        snprintf(msg, sizeof msg, "%s: not an FMU state of this FMU", fn);
        logf_(c, SHELL_ERROR, msg);
        return SHELL_ERROR;
    }
    memcpy(&c->d, d, sizeof c->d);
    kind_restored(&c->d);
    c->state = (RunState)d->mode;
    return SHELL_OK;
}

static int state_free(Instance *c, const char *fn, void **s) {
    if (*s == NULL) return SHELL_OK;
    if (own_state(*s) == NULL) {
        char msg[96];
        snprintf(msg, sizeof msg, "%s: not an FMU state of this FMU", fn);
        logf_(c, SHELL_ERROR, msg);
        return SHELL_ERROR;
    }
    aj_registry_remove(AJ_REG_STATE, *s);
    shell_free(c, *s);
    *s = NULL;
    return SHELL_OK;
}

static int state_serialize(Instance *c, const char *fn, const void *s, unsigned char *b, size_t n) {
    if (own_state(s) == NULL || b == NULL) return SHELL_ERROR;
    if (n < sizeof(Dynamic)) {
        char msg[128];
        snprintf(msg, sizeof msg, "%s: the buffer is smaller than the serialized state's size", fn);
        logf_(c, SHELL_ERROR, msg);
        return SHELL_ERROR;
    }
    memcpy(b, s, sizeof(Dynamic));
    return SHELL_OK;
}

static int state_deserialize(Instance *c, const char *fn, const unsigned char *b, size_t n, void **s) {
    Dynamic *d;
    char msg[128];
    if (b == NULL || s == NULL) return SHELL_ERROR;
    if (n != sizeof(Dynamic)) {
        snprintf(msg, sizeof msg, "%s: not a serialized state of this FMU (its size)", fn);
        logf_(c, SHELL_ERROR, msg);
        return SHELL_ERROR;
    }
    d = (Dynamic *)shell_alloc(c, sizeof(Dynamic));
    if (d == NULL) return SHELL_ERROR;
    memcpy(d, b, sizeof *d);
    if (!fits(d)) {
        shell_free(c, d);
        snprintf(msg, sizeof msg, "%s: not a serialized state of this FMU (its header)", fn);
        logf_(c, SHELL_ERROR, msg);
        return SHELL_ERROR;
    }
    if (aj_registry_add(AJ_REG_STATE, d) != 0) {
        shell_free(c, d);
        return SHELL_ERROR;
    }
    *s = d;
    return SHELL_OK;
}

#endif
