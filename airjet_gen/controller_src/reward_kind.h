/*
 * The reward FMU's kind (AirJetReward, FMI 2.0 fmi2_reward.c and 3.0 fmi3_reward.c): its variables, its Dynamic
 * (what an FMU state holds), its inputs and its period.  The including file defines KIND_MAGIC and AIRJET_SHELL
 * (the API shell) first.
 */
#ifndef AIRJET_REWARD_KIND_H
#define AIRJET_REWARD_KIND_H

#include "airjet_fmu_guid.h"
#include "conveying_episode.h"
#include "fmi2_shell_state.h"

#define KIND_PERIOD AIRJET_LEARNING_PERIOD
#define KIND_GUID AIRJET_FMU_GUID

typedef struct {
    DYNAMIC_HEADER;
    AjEpisode ep;
    int32_t max_periods;
    int32_t call, flags; /* the outputs */
} Dynamic;

typedef struct {
    double x, y; /* m */
} Inputs;

#include AIRJET_SHELL

/* the variables, in the order of their value references (learning_cells.py writes the model descriptions) */
static const ShellVar kind_table[] = {
    VAR("x", V_FLOAT64, SETTABLE, in.x, 0, 0),
    VAR("y", V_FLOAT64, SETTABLE, in.y, 0, 0),
    VAR("reward", V_FLOAT64, 0, d.ep.reward, 0, 0),
    VAR("call", V_BOOLEAN, 0, d.call, 0, 0),
    VAR("flags", V_INT32, 0, d.flags, 0, 0),
    VAR("done", V_BOOLEAN, 0, d.ep.done, 0, 0),
    VAR("max_periods", V_INT32, FIXED, d.max_periods, 1, INT_MAX_),
#ifdef SHELL_TIME
    SHELL_TIME,
#endif
};

KIND_TABLE(kind_table)

static int kind_fresh(Dynamic *d) {
    d->max_periods = AIRJET_LEARNING_MAX_PERIODS;
    return 0;
}

static void kind_begin(Instance *c) { (void)c; }
static int kind_fits(const Dynamic *d) { return d->max_periods >= 1; }
static void kind_take_tables(Dynamic *into, const Dynamic *file) { (void)into, (void)file; }
static void kind_restored(Dynamic *d) { (void)d; }

static const char *kind_period(Instance *c) {
    uint8_t flags;
    c->d.call = episode_step(&c->d.ep, c->d.max_periods, c->in.x, c->in.y, &flags);
    c->d.flags = flags;
    return NULL;
}

#endif
