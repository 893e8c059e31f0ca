/*
 * The learning cell FMU's kind (AirJetLearningCell, FMI 2.0 fmi2_cell.c and 3.0 fmi3_cell.c): its variables'
 * value references, its Dynamic (what an FMU state and a tables file hold), its inputs and its period.  The
 * including file defines KIND_MAGIC and AIRJET_SHELL (the API shell) first.
 */
#ifndef AIRJET_CELL_KIND_H
#define AIRJET_CELL_KIND_H

#include "airjet_fmu_guid.h"
#include "airjet_learning_config.h"
#include "airjet_learning_fmu.h"
#include "fmi2_shell_state.h"
#include "learning_cell.h"

#define KIND_PERIOD AIRJET_LEARNING_PERIOD
#define KIND_GUID AIRJET_FMU_GUID

typedef struct {
    int64_t steps;
    int32_t started, done; /* done: the cell has made the episode's last call */
    double reward;
} AjEpisode;

typedef struct {
    DYNAMIC_HEADER;
    AjEpisode ep;
    int32_t cell, seed, learning;
    uint8_t held_bits; /* the bits of the step before: the sample of the call due now */
    int8_t valve;
    AjLearningCell state;
} Dynamic;

typedef struct {
    uint8_t bit[5];
    double reward;
    uint8_t call;
    int32_t flags;
} Inputs;

#include AIRJET_SHELL

/* the variables, in the order of their value references (learning_cells.py writes the model descriptions) */
static const ShellVar kind_table[] = {
    VAR("bit_1", V_BOOLEAN, SETTABLE, in.bit[0], 0, 0),
    VAR("bit_2", V_BOOLEAN, SETTABLE, in.bit[1], 0, 0),
    VAR("bit_3", V_BOOLEAN, SETTABLE, in.bit[2], 0, 0),
    VAR("bit_4", V_BOOLEAN, SETTABLE, in.bit[3], 0, 0),
    VAR("bit_5", V_BOOLEAN, SETTABLE, in.bit[4], 0, 0),
    VAR("reward", V_FLOAT64, SETTABLE, in.reward, 0, 0),
    VAR("call", V_BOOLEAN, SETTABLE, in.call, 0, 0),
    VAR("flags", V_INT32, SETTABLE, in.flags, 0, 7), /* start 1, end 2, terminal 4 */
    VAR("valve", V_INT8, 0, d.valve, 0, 0),
    VAR("cell", V_INT32, FIXED, d.cell, 0, (long)AIRJET_LEARNING_N_CELLS - 1),
    VAR("seed", V_INT32, FIXED, d.seed, 0, INT_MAX_),
    VAR("learning", V_BOOLEAN, FIXED, d.learning, 0, 0),
    VAR("tables_in", V_STRING, FIXED, tables_in, 0, 0),
    VAR("tables_out", V_STRING, FIXED, tables_out, 0, 0),
    VAR("done", V_BOOLEAN, 0, d.ep.done, 0, 0),
#ifdef SHELL_TIME
    SHELL_TIME,
#endif
};

KIND_TABLE(kind_table)

static int kind_fresh(Dynamic *d) {
    static const uint64_t no_words[1] = {0};
    d->cell = 0, d->seed = AIRJET_LEARNING_SEED, d->learning = 1;
    return airjet_learning_setup(&d->state, 0, 1, no_words, 0) == 0 ? 0 : -1;
}

static void kind_begin(Instance *c) {
    AjLearningCell *cell = &c->d.state;
    cell->agent = (uint32_t)c->d.cell;
    cell->key_words[0] = (uint64_t)(uint32_t)c->d.seed;
    cell->n_key_words = 1;
    cell->learning = c->d.learning != 0;
}

static int kind_fits(const Dynamic *d) { return d->cell >= 0 && d->cell < (int32_t)AIRJET_LEARNING_N_CELLS; }

static void kind_take_tables(Dynamic *into, const Dynamic *file) { into->state = file->state; }

static void kind_restored(Dynamic *d) { d->state.rule = &airjet_learning_rule; }

static const char *kind_period(Instance *c) {
    Dynamic *d = &c->d;
    uint8_t bits = 0;
    int k;
    d->ep.steps += 1;
    if (d->ep.steps > 1 && c->in.call && !d->ep.done) { /* the first step's inputs are no exchange */
        const uint8_t flags = (uint8_t)c->in.flags;
        d->valve = aj_learning_cell_period(&d->state, d->held_bits, c->in.reward, flags);
        d->ep.reward = c->in.reward;
        if (flags & AJ_CELL_END) d->ep.done = 1;
    }
    for (k = 0; k < 5; k++) bits = (uint8_t)(bits | (c->in.bit[k] ? 1u << k : 0u));
    d->held_bits = bits;
    return NULL;
}

#endif
