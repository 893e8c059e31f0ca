/*
 * The learning controllers' period over a batch (learn_batch.c): the structures that point at
 * the Python controllers' arrays (airjet_ctrl.native mirrors them) and the act / learn calls,
 * also called by the master's lockstep (master_step.c).
 */
#ifndef AIRJET_LEARN_BATCH_H
#define AIRJET_LEARN_BATCH_H

#include <stdint.h>

#include "learn_cell.h"

/* A batch's tables (IndependentLearners and its subclasses): flat agent f = run * n_agents + agent
 * owns block f of every table (n_states x n_actions doubles); NULL where the learner has none. */
typedef struct {
    AjRule rule;
    int32_t n_agents, n_runs;
    double *Q, *Qmax, *F, *E;
    uint8_t *visited;
    int64_t *last_greedy, *policy; /* (n_flat x n_states) */
    int64_t *trace_cell;           /* (n_flat x trace_cap), cells within each agent's block */
    double *trace_e;
    int32_t trace_cap;
} AjLearners;

/* the broadcast-state controller (TabularController) */
typedef struct {
    AjLearners *L;
    int32_t obs_width;             /* columns of an observation row (6) */
    int32_t n_pos, pos[2];         /* the observation's columns the state codes */
    int32_t n_axes;                /* 2 * n_pos: positions, then displacements */
    double low[4], scale[4], last[4];
    int64_t stride[4];
    uint64_t *keys;
    int64_t *k;
    double *prev;                  /* (R x n_pos) */
    uint8_t *has_prev, *pending, *started;
    int64_t *s, *a;                /* (R * A) */
    int32_t n_nozzles;
    const int64_t *agent_of_nozzle; /* (M), -1: kept closed */
} AjTabular;

/* the fully decentralized controller (OptionsController) */
typedef struct {
    AjLearners *L;
    int32_t on_change;
    int32_t n_detectors;
    const int64_t *view; /* (A x 5), -1: no detector */
    uint64_t *keys;
    int64_t *k;
    uint8_t *started;
    int64_t *o, *a; /* (R * A): the last period's observation and action */
    uint8_t *held, *option;
    int64_t *s_bar, *a_bar;
    double *r_bar, *g_bar;
    int64_t *counts; /* (R x 5) or NULL: local.COUNTS per run (periods, decisions, e_differs_from_q, updates,
                        self_transitions), the controller's diagnostics */
} AjOptions;

void airjet_tabular_act(AjTabular *c, const double *obs, const uint8_t *active, int32_t learning, int8_t *valves);
void airjet_tabular_learn(AjTabular *c, const double *rewards, const double *next_obs, const uint8_t *terminated,
                          const uint8_t *truncated, const uint8_t *active, int32_t learning);
void airjet_options_act(AjOptions *c, const uint8_t *detectors, const uint8_t *active, int32_t learning,
                        int8_t *valves);
void airjet_options_learn(AjOptions *c, const double *rewards, const uint8_t *next_detectors,
                          const uint8_t *terminated, const uint8_t *truncated, const uint8_t *active,
                          int32_t learning);

#endif
