/*
 * AirJet exported controllers: the per-period API.
 *
 * One call per sample period T (the plant FMU's step, airjet_policy.h says it): the
 * observation in, one valve command per nozzle out.  C99, no heap, no global mutable
 * state: the tables are const and generated (airjet_policy.c), and what must persist
 * between periods is in an explicit airjet_controller_state that the caller owns.
 *
 * Units of the observation (the Python controllers' units, airjet_ctrl.controller):
 *   obs[0] x     mm      x of the object's centre (east)
 *   obs[1] y     mm      y of the object's centre (north)
 *   obs[2] theta rad     orientation
 *   obs[3] vx    mm/s    x-speed
 *   obs[4] vy    mm/s    y-speed
 *   obs[5] omega rad/s   angular speed
 * detectors[j]: 1 when detector j (layout order, the FMU's sensor[j + 1]) is covered, else 0.
 * valves[i]: -1 blows towards -axis, 0 closed, +1 blows towards +axis (the FMU's valve[i + 1]).
 */
#ifndef AIRJET_CONTROLLER_H
#define AIRJET_CONTROLLER_H

#include <stdint.h>

#define AIRJET_OBS_FIELDS 6
#define AIRJET_LOCAL_OBSERVATIONS 32
#define AIRJET_VIEW 5

/* what a controller reads and how it decides */
enum {
    AIRJET_CTRL_STATIC = 1,   /* a programmable vector field: fixed commands */
    AIRJET_CTRL_LOCAL = 2,    /* fully decentralized: each nozzle's 5 detector bits -> its command */
    AIRJET_CTRL_TABULAR = 3,  /* semi-decentralized: tile-coded (position, displacement) -> each agent's command */
    AIRJET_CTRL_DYNAMIC = 4   /* closed-loop dynamic vector field: LQR force, thrust map, allocation */
};

/* A single regular grid over (positions, displacements since the previous period):
 * cell_k = floor((f_k - low_k) * scale_k) clipped to [0, last_k] (NaN: last_k),
 * state = sum_k cell_k * stride_k. */
typedef struct {
    int32_t n_axes;     /* 2 * n_pos */
    int32_t n_pos;      /* 1 (y) or 2 (x, y) */
    int32_t pos[2];     /* observation field of each position */
    double low[4];      /* mm */
    double scale[4];    /* cells per mm */
    int32_t last[4];    /* cells - 1 */
    int32_t stride[4];
} airjet_tiling;

/* The closed-loop dynamic vector field's constants (SI inside, see airjet_ctrl.dynamic_vf). */
typedef struct {
    int32_t has_law[2];           /* axis x, y: 1 when the axis has a feedback law */
    double k_p[2], k_v[2];        /* N/m, N s/m */
    double p_ref[2], v_ref[2];    /* m, m/s */
    double c;                     /* viscous coefficient K eta, kg/s */
    double weight[2];             /* allocation weights of the x and y force errors */
    int32_t sweeps;               /* allocation sweeps */
    int32_t n_live;               /* controllable nozzles */
    const int16_t *nozzle;        /* [n_live] nozzle index of each controllable nozzle */
    const double *e;              /* [n_live][2] jet axis */
    const double *t;              /* [n_live][2] lateral direction */
    const double *xy;             /* [n_live][2] nozzle centre, mm */
    int32_t n_along, n_lateral;   /* thrust map grid */
    const double *along;          /* [n_along] mm */
    const double *lateral;        /* [n_lateral] mm */
    const double *force;          /* [2][n_along][n_lateral][2] N: valve +1 / -1, (along, across) */
} airjet_dvf;

typedef struct {
    int32_t kind;
    int32_t n_nozzles;
    int32_t n_detectors;
    const int8_t *valves;            /* STATIC: [n_nozzles] */
    const int8_t *cell_commands;     /* LOCAL: [n_nozzles][32], column 0 is 0 */
    const int16_t *view;             /* LOCAL: [n_nozzles][5] detector of each view position, -1 none */
    const airjet_tiling *tiling;     /* TABULAR */
    int32_t n_agents;                /* TABULAR */
    int32_t n_states;                /* TABULAR */
    const int8_t *agent_commands;    /* TABULAR: [n_agents][n_states] */
    const int16_t *agent_of_nozzle;  /* TABULAR: [n_nozzles], -1 kept closed */
    const airjet_dvf *dvf;           /* DYNAMIC */
} airjet_controller;

/* What persists between periods: the previous position of the tiling (TABULAR). */
typedef struct {
    double prev[2];
    int32_t has_prev;
} airjet_controller_state;

/* Start of an episode (forgets the previous position). */
void airjet_controller_reset(airjet_controller_state *state);

/* One period: obs (6 doubles, units above; may be NULL for LOCAL and STATIC) and detectors
 * (n_detectors bytes; may be NULL for STATIC, TABULAR and DYNAMIC) in, valves (n_nozzles) out.
 * Returns 0, or -1 for a NULL argument the controller needs or an unknown kind (valves
 * then all 0 when valves is not NULL). */
int airjet_controller_step(const airjet_controller *controller, airjet_controller_state *state,
                           const double *obs, const uint8_t *detectors, int8_t *valves);

#endif
