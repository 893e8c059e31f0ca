/*
 * The reward FMU's kind (AirJetReward, FMI 2.0 fmi2_reward.c and 3.0 fmi3_reward.c): its variables' value
 * references, its Dynamic (what an FMU state and a tables file hold), its inputs and its period.  The including
 * file defines KIND_MAGIC and AIRJET_SHELL (the API shell) first.
 */
#ifndef AIRJET_REWARD_KIND_H
#define AIRJET_REWARD_KIND_H

#include "airjet_fmu_guid.h"
#include "conveying_episode.h"
#include "fmi2_shell_state.h"

#define VR_X 0u
#define VR_Y 1u
#define VR_REWARD 2u
#define VR_CALL 3u
#define VR_FLAGS 4u
#define VR_DONE 5u
#define VR_MAX_PERIODS 6u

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

static int kind_fresh(Dynamic *d) {
    d->max_periods = AIRJET_LEARNING_MAX_PERIODS;
    return 0;
}

static void kind_begin(Instance *c) { (void)c; }
static int kind_fits(const Dynamic *d) { return d->max_periods >= 1; }
static void kind_take_tables(Dynamic *into, const Dynamic *file) { (void)into, (void)file; }
static void kind_restored(Dynamic *d) { (void)d; }

static void kind_period(Instance *c) {
    uint8_t flags;
    c->d.call = episode_step(&c->d.ep, c->d.max_periods, c->in.x, c->in.y, &flags);
    c->d.flags = flags;
}

#endif
