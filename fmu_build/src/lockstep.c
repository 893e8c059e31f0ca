/*
 * The learning lockstep in one crossing: co_sim.core.batch.BatchSimulation's periods, for
 * learning controllers on the C path, run in C until a run's episode ends.  Each period is the
 * Python loop's (_periods), in its order:
 *   1. the learners act on every active run's observation (the state at its period k, or the
 *      detectors), or, under command delay 1, the command of the last sample is applied and
 *      the sample of this one taken;
 *   2. every active plant does its period (airjet_master_batch), detectors read when observed;
 *   3. each run's new state, the task's reward and end (eqs. 12 and 13, the numpy versions of
 *      co_sim.core.tasks being the reference), the time limit;
 *   4. the learners learn the transition.
 * It returns after the first period in which an episode ends (Python records it and starts
 * the next), or on an FMI failure.  Built into libairjet_step.so; not part of any FMU.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "learn_batch.h"
#include "master_step.h"

#define AJ_EXPORT __attribute__((visibility("default")))

/* The version of AjLockstep: co_sim uses the lockstep only if it knows it. */
#define AIRJET_LOCKSTEP_VERSION 1
AJ_EXPORT int airjet_lockstep_version(void) { return AIRJET_LOCKSTEP_VERSION; }

enum { AJ_TASK_STABILIZATION = 0, AJ_TASK_CONVEYING = 1 };
enum { AJ_CONTROLLER_TABULAR = 0, AJ_CONTROLLER_OPTIONS = 1 };

/* One controller of the batch (ControllerGroup's members, or the one controller): slots first .. first + n - 1. */
typedef struct {
    int32_t kind; /* AJ_CONTROLLER_* */
    int32_t first, n, learning;
    void *ctl; /* AjTabular * or AjOptions * */
} AjMember;

typedef struct {
    /* the plants (BatchPlant) */
    AirJetPeriod *const *periods; /* R: each plant's period structure */
    AirJetPeriod **rows;          /* R scratch: the active plants' */
    double *time, *t_base;        /* R */
    int64_t *plant_k;             /* R: each plant's periods since its base time */
    double period;
    double *t_rows, *h_rows; /* R scratch */
    fmi2GetBooleanTYPE *get_boolean;
    const fmi2ValueReference *vr_sensor;
    int32_t n_detectors;
    int32_t *sensor_raw; /* (R, D) scratch, packed by active row */
    uint8_t *sensors;    /* (R, D): BatchPlant.sensors */
    const double *outputs;
    int32_t n_outputs; /* (R, n_outputs): BatchPlant.outputs */
    int8_t *cmd;       /* (R, M): the plants' staged commands */
    /* the task */
    int32_t task;
    double bx0, bx1, by0, by1;  /* the area the centre must stay in (Task.bounds), mm */
    double ax0, ax1, ay0, ay1;  /* the layout's area (Conveying's reward), mm */
    double y_g, rho, x_target; /* mm */
    double to_obs[6];
    /* the lockstep (_Lockstep) */
    int32_t R, M, n_max, delayed, learn, uses_detectors;
    int64_t *k;          /* R: each run's period in its episode */
    uint8_t *active;     /* R */
    double *states;      /* (R, n_max + 1, 6) */
    double *rewards;     /* (R, n_max) */
    int8_t *valves;      /* (R, n_max, M) or NULL */
    int8_t *pending;     /* (R, M) */
    uint8_t *terminated, *truncated; /* R, out */
    uint8_t *acting;     /* R scratch */
    double *obs, *obs_next, *r_now; /* (R, 6), (R, 6), (R) scratch */
    int8_t *sampled;     /* (R, M) scratch */
    int32_t n_members;
    AjMember *members;
    /* out */
    int32_t status;       /* the FMI status of a failure */
    int64_t failed_plant; /* its plant */
} AjLockstep;

static void act(AjLockstep *L, const uint8_t *mask, int8_t *out) {
    int32_t j;
    for (j = 0; j < L->n_members; j++) {
        const AjMember *m = &L->members[j];
        if (m->kind == AJ_CONTROLLER_OPTIONS)
            airjet_options_act((AjOptions *)m->ctl, L->sensors + (size_t)m->first * L->n_detectors, mask + m->first,
                               m->learning, out + (size_t)m->first * L->M);
        else
            airjet_tabular_act((AjTabular *)m->ctl, L->obs + (size_t)m->first * 6, mask + m->first, m->learning,
                               out + (size_t)m->first * L->M);
    }
}

static void learn(AjLockstep *L) {
    int32_t j, r;
    for (j = 0; j < L->n_members; j++) {
        const AjMember *m = &L->members[j];
        int any = 0;
        for (r = m->first; r < m->first + m->n; r++) any |= L->acting[r];
        if (!any) continue; /* ControllerGroup.learn_batch: a member with no active run is not called */
        if (m->kind == AJ_CONTROLLER_OPTIONS)
            airjet_options_learn((AjOptions *)m->ctl, L->r_now + m->first,
                                 L->sensors + (size_t)m->first * L->n_detectors, L->terminated + m->first,
                                 L->truncated + m->first, L->acting + m->first, m->learning);
        else
            airjet_tabular_learn((AjTabular *)m->ctl, L->r_now + m->first, L->obs_next + (size_t)m->first * 6,
                                 L->terminated + m->first, L->truncated + m->first, L->acting + m->first,
                                 m->learning);
    }
}

/* Task.terminated: the centre has left the bounds (NaN too) */
static int left(const AjLockstep *L, const double *s) {
    return !(L->bx0 <= s[0] && s[0] <= L->bx1 && L->by0 <= s[1] && s[1] <= L->by1);
}

/* Task.reward of the transition s_prev -> s */
static double reward(const AjLockstep *L, const double *s, const double *s_prev) {
    if (L->task == AJ_TASK_STABILIZATION) { /* eq. (12) */
        const double lo = L->y_g - L->rho, hi = L->y_g + L->rho;
        const int held = lo <= s[1] && s[1] <= hi && lo <= s_prev[1] && s_prev[1] <= hi;
        return left(L, s) ? -1.0 : (held ? 1.0 : 0.0);
    }
    /* eq. (13) */
    if (s[1] >= L->ay1) {
        const double d = s[0] - L->x_target;
        return 10.0 * exp(-(d * d) / 2.0);
    }
    return (s[0] < L->ax0 || s[0] > L->ax1 || s[1] < L->ay0) ? -3.0 : 0.0;
}

/* One period of every active run; returns the number of episodes it ended, or -1 on an FMI failure. */
/* long: one period of R runs in its four numbered steps (the commands, the plants, states with rewards and
 * ends, learning), in the order of co_sim.core.batch's Python loop it replaces */
static int32_t one_period(AjLockstep *L) {
    const int32_t R = L->R, M = L->M, D = L->n_detectors;
    int32_t r, j, n_rows = 0, ended = 0, any_acting = 0;
    int status;
    size_t failed = 0;
    /* 1. the commands */
    for (r = 0; r < R; r++) {
        L->acting[r] = L->active[r] && (!L->delayed || L->k[r] >= 1);
        any_acting |= L->acting[r];
        if (!L->uses_detectors) memcpy(L->obs + (size_t)r * 6, L->states + ((size_t)r * (L->n_max + 1) + L->k[r]) * 6,
                                       6 * sizeof(double));
    }
    if (!L->delayed) {
        act(L, L->active, L->cmd);
    } else { /* the command of each run's sample at t_(k-1); the sample at t_0 is not taken */
        memcpy(L->cmd, L->pending, (size_t)R * M);
        if (any_acting) {
            act(L, L->acting, L->sampled);
            for (r = 0; r < R; r++)
                if (L->acting[r]) memcpy(L->pending + (size_t)r * M, L->sampled + (size_t)r * M, (size_t)M);
        }
    }
    if (L->valves)
        for (r = 0; r < R; r++)
            if (L->active[r]) {
                const int64_t kk = L->k[r] < L->n_max - 1 ? L->k[r] : L->n_max - 1;
                memcpy(L->valves + ((size_t)r * L->n_max + kk) * M, L->cmd + (size_t)r * M, (size_t)M);
            }
    /* 2. the plants */
    for (r = 0; r < R; r++) {
        if (!L->active[r]) continue;
        L->rows[n_rows] = (AirJetPeriod *)L->periods[r];
        L->t_rows[n_rows] = L->time[r];
        L->h_rows[n_rows] = (L->t_base[r] + (double)(L->plant_k[r] + 1) * L->period) - L->time[r];
        n_rows++;
    }
    status = airjet_master_batch(L->rows, (size_t)n_rows, L->t_rows, L->h_rows,
                                 L->uses_detectors ? L->get_boolean : NULL, L->vr_sensor, (size_t)D,
                                 L->uses_detectors ? L->sensor_raw : NULL, &failed);
    if (status > fmi2Warning) {
        for (r = 0, j = 0; r < R; r++)
            if (L->active[r] && (size_t)j++ == failed) L->failed_plant = r;
        L->status = status;
        return -1;
    }
    for (r = 0, j = 0; r < R; r++) {
        int32_t d;
        if (!L->active[r]) continue;
        if (L->uses_detectors)
            for (d = 0; d < D; d++) L->sensors[(size_t)r * D + d] = L->sensor_raw[(size_t)j * D + d] != 0;
        L->time[r] = L->t_base[r] + (double)(L->plant_k[r] + 1) * L->period;
        L->plant_k[r] += 1;
        j++;
    }
    /* 3. states, rewards, ends */
    for (r = 0; r < R; r++) {
        L->terminated[r] = L->truncated[r] = 0;
        if (!L->active[r]) {
            memcpy(L->obs_next + (size_t)r * 6, L->obs + (size_t)r * 6, 6 * sizeof(double));
            L->r_now[r] = 0.0;
            continue;
        }
        {
            const int64_t kk = L->k[r];
            double *s_prev = L->states + ((size_t)r * (L->n_max + 1) + kk) * 6, *s = s_prev + 6;
            int32_t i;
            for (i = 0; i < 6; i++) s[i] = L->outputs[(size_t)r * L->n_outputs + i] * L->to_obs[i];
            memcpy(L->obs_next + (size_t)r * 6, s, 6 * sizeof(double));
            L->r_now[r] = reward(L, s, s_prev);
            L->rewards[(size_t)r * L->n_max + kk] = L->r_now[r];
            L->terminated[r] = (uint8_t)left(L, s);
            L->truncated[r] = !L->terminated[r] && kk + 1 == L->n_max;
            ended += L->terminated[r] || L->truncated[r];
        }
    }
    /* 4. learning */
    if (L->learn && any_acting) learn(L);
    for (r = 0; r < R; r++)
        if (L->active[r]) L->k[r] += 1;
    return ended;
}

/*
 * Periods of every active run until an episode ends (at most max_periods): returns the periods
 * run, or -1 on an FMI failure (L->status, L->failed_plant).  terminated / truncated then flag
 * the runs whose episode ended in the last period.
 */
AJ_EXPORT int64_t airjet_lockstep_run(AjLockstep *L, int64_t max_periods) {
    int64_t n = 0;
    int32_t r;
    while (n < max_periods) {
        int any = 0;
        int32_t ended;
        for (r = 0; r < L->R; r++) any |= L->active[r];
        if (!any) break;
        ended = one_period(L);
        if (ended < 0) return -1;
        n++;
        if (ended > 0) break;
    }
    return n;
}
