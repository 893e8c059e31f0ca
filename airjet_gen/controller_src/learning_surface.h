/*
 * The surface's learning cells as one learning FMU: what its FMI 2.0 and FMI 3.0 wrappers share (the run,
 * the tables, one step; read fmi2_learning.c's header comment).  The includer defines AIRJET_SHELL, the
 * FMI shell to put over it ("fmi2_shell.h" or "fmi3_shell.h"), and may define KIND_MAGIC.
 */
#ifndef AIRJET_LEARNING_SURFACE_H
#define AIRJET_LEARNING_SURFACE_H

#include "airjet_cell.h"
#include "airjet_learning_config.h"
#include "airjet_learning_fmu.h"
#include "airjet_learning_view.h"
#include "conveying_episode.h"
#include "fmi2_shell_state.h"
#include "learning_cell.h"

#define N_DET AIRJET_LEARNING_N_DETECTORS
#define N_CELLS AIRJET_LEARNING_N_CELLS

#define KIND_PERIOD AIRJET_LEARNING_PERIOD
#define KIND_GUID AIRJET_LEARNING_GUID
#ifndef KIND_MAGIC
#define KIND_MAGIC 0x414c524eu /* "ALRN": FMI 2.0 */
#endif

/* What the FMU state and the tables files hold: everything that changes during a run. */
typedef struct {
    DYNAMIC_HEADER;
    AjEpisode ep;
    int32_t seed, learning, max_periods;
    int32_t episode; /* this run's episode number (-1: none started yet) */
    int8_t valves[N_CELLS];
    AjLearningCell cells[N_CELLS];
} Dynamic;

typedef struct {
    double x, y;           /* m */
    uint8_t sensor[N_DET];
} Inputs;

#include AIRJET_SHELL

/* the variables, in the order of their value references (learning_cells.py writes the model descriptions) */
static const ShellVar kind_table[] = {
    VAR("x", V_FLOAT64, SETTABLE, in.x, 0, 0),
    VAR("y", V_FLOAT64, SETTABLE, in.y, 0, 0),
    VAR("reward", V_FLOAT64, 0, d.ep.reward, 0, 0),
    VAR_ARRAY("sensor", V_BOOLEAN, SETTABLE, in.sensor, N_DET),
    VAR("done", V_BOOLEAN, 0, d.ep.done, 0, 0),
    VAR("learning", V_BOOLEAN, FIXED, d.learning, 0, 0),
    VAR_ARRAY("valve", V_INT8, 0, d.valves, N_CELLS),
    VAR("seed", V_INT32, FIXED, d.seed, 0, INT_MAX_),
    VAR("max_periods", V_INT32, FIXED, d.max_periods, 1, INT_MAX_),
    VAR("episode", V_INT32, 0, d.episode, 0, 0),
    VAR("tables_in", V_STRING, FIXED, tables_in, 0, 0),
    VAR("tables_out", V_STRING, FIXED, tables_out, 0, 0),
#ifdef SHELL_TIME
    SHELL_TIME,
#endif
};

KIND_TABLE(kind_table)

static int kind_fresh(Dynamic *d) { /* fresh cells, the parameters at their start values */
    static const uint64_t no_words[1] = {0};
    uint32_t i;
    d->seed = AIRJET_LEARNING_SEED, d->learning = 1, d->max_periods = AIRJET_LEARNING_MAX_PERIODS;
    d->episode = -1;
    for (i = 0; i < N_CELLS; i++)
        if (airjet_learning_setup(&d->cells[i], i, 1, no_words, 0) != 0) return -1;
    return 0;
}

static void kind_begin(Instance *c) { /* the parameters into every cell */
    uint32_t i;
    for (i = 0; i < N_CELLS; i++) {
        c->d.cells[i].key_words[0] = (uint64_t)(uint32_t)c->d.seed;
        c->d.cells[i].n_key_words = 1;
        c->d.cells[i].learning = c->d.learning != 0;
    }
}

static int kind_fits(const Dynamic *d) { (void)d; return 1; }

static void kind_take_tables(Dynamic *into, const Dynamic *file) { memcpy(into->cells, file->cells, sizeof into->cells); }

/* cells copied in point at this build's rule (a pointer from another process is no address here) */
static void kind_restored(Dynamic *d) {
    uint32_t i;
    for (i = 0; i < N_CELLS; i++) d->cells[i].rule = &airjet_learning_rule;
}

static const char *kind_period(Instance *c) {
    Dynamic *d = &c->d;
    uint8_t flags;
    uint32_t i;
    if (!episode_step(&d->ep, d->max_periods, c->in.x, c->in.y, &flags)) return NULL;
    if (flags & AJ_CELL_START) d->episode = (int32_t)d->cells[0].episode;
    for (i = 0; i < N_CELLS; i++) {
        const uint8_t bits = airjet_cell_observation(AIRJET_LEARNING_VIEW[i], c->in.sensor);
        d->valves[i] = aj_learning_cell_period(&d->cells[i], bits, d->ep.reward, flags);
    }
    return NULL;
}

#endif
