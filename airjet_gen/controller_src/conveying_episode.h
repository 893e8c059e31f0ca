/*
 * The conveying task's reward (eq. 13 of the paper) and episode end from the part's position, and the
 * clock of one learning episode in an FMI master: what the learning FMUs share.  Needs the area and
 * the target of airjet_learning_fmu.h (mm).
 */
#ifndef AIRJET_CONVEYING_EPISODE_H
#define AIRJET_CONVEYING_EPISODE_H

#include <math.h>
#include <stdint.h>

#include "airjet_learning_fmu.h"
#include "learning_cell.h"

/* One episode's clock: the steps of the run, whether the cells have started and whether it ended. */
typedef struct {
    int64_t steps;   /* fmi2DoStep calls of this run */
    int32_t started; /* the cells' first call was made */
    int32_t done;    /* the episode has ended */
    double reward;   /* the last period's reward */
} AjEpisode;

/* co_sim.core.tasks.Conveying.reward of the centre at (x, y), mm */
static double conveying_reward(double x, double y) {
    if (y >= AIRJET_AREA_Y1) {
        const double d = x - AIRJET_X_TARGET;
        return 10.0 * exp(-(d * d) / 2.0);
    }
    return (x < AIRJET_AREA_X0 || x > AIRJET_AREA_X1 || y < AIRJET_AREA_Y0) ? -3.0 : 0.0;
}

/* co_sim.core.tasks.Task.terminated: the centre has left the surface (NaN too) */
static int conveying_left(double x, double y) {
    return !(AIRJET_AREA_X0 <= x && x <= AIRJET_AREA_X1 && AIRJET_AREA_Y0 <= y && y <= AIRJET_AREA_Y1);
}

/*
 * One step of the run from the sample at its start (x, y in m, as the plant outputs them): 1 when the
 * cells' period call is due, with its flags (learning_cell.h) in *flags and the reward in e->reward.
 *   step 0: the inputs are not a sample (masters differ on what they pass first): no call;
 *   step 1: the episode is over before it began if the centre has left or max_periods <= 1; else START;
 *   step k > 1: the reward of the period that ended, and END (| TERMINAL) at the episode's end.
 * After the end: no call.
 */
static int episode_step(AjEpisode *e, int32_t max_periods, double x_m, double y_m, uint8_t *flags) {
    const double x = x_m * 1e3, y = y_m * 1e3; /* the task's units, mm: the master's observation */
    e->steps += 1;
    *flags = 0;
    if (e->steps == 1 || e->done) return 0;
    if (!e->started) {
        if (conveying_left(x, y) || e->steps - 1 >= (int64_t)max_periods) { /* ended before any call */
            e->done = 1;
            return 0;
        }
        *flags = AJ_CELL_START;
        e->started = 1;
        e->reward = 0.0;
        return 1;
    }
    {
        const int terminal = conveying_left(x, y);
        const int limit = !terminal && e->steps - 1 >= (int64_t)max_periods;
        e->reward = conveying_reward(x, y);
        if (terminal || limit) {
            *flags = (uint8_t)(AJ_CELL_END | (terminal ? AJ_CELL_TERMINAL : 0));
            e->done = 1;
        }
    }
    return 1;
}

#endif
