/*
 * The learning controllers' period for a batch of R runs of A agents, in C: one call acts
 * (every deciding agent's epsilon-greedy choice) and one call learns (every agent's update),
 * over the tables that airjet_ctrl's Python classes own (numpy arrays, passed by pointer).
 *
 * - airjet_tabular_*: airjet_ctrl.tabular.TabularController (the broadcast state, tile-coded;
 *   Q-learning, Watkins Q(lambda));
 * - airjet_options_*: airjet_ctrl.local.OptionsController (five local detector bits, the
 *   controlled / non-controlled framework of eqs. 14-17, every-period or on-change; Q-learning,
 *   hysteretic, SOaN, distributed Q, recursive FMQ).
 *
 * Each follows its Python method operation by operation; the agents' own work is
 * learn_cell.c's, one cell at a time.  The variates are airjet_ctrl.randomness's counter-based
 * SplitMix64 draws.  Built into build/libairjet_step.so beside master_step.c.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>

#include "learn_batch.h"

#define AJ_EXPORT __attribute__((visibility("default")))

/* The version of the structures below: airjet_ctrl.native uses the library only if it knows it. */
#define AIRJET_LEARN_VERSION 2
AJ_EXPORT int airjet_learn_version(void) { return AIRJET_LEARN_VERSION; }
/* The most agents of one run the broadcast-state controller's C step takes (its scratch arrays). */
#define AJ_MAX_AGENTS 4096
AJ_EXPORT int airjet_learn_max_agents(void) { return AJ_MAX_AGENTS; }

static AjCell cell_of(const AjLearners *L, size_t f) {
    const size_t block = (size_t)L->rule.n_states * (size_t)L->rule.n_actions;
    const size_t rows = (size_t)L->rule.n_states;
    AjCell c;
    c.Q = L->Q + f * block;
    c.Qmax = L->Qmax ? L->Qmax + f * block : NULL;
    c.F = L->F ? L->F + f * block : NULL;
    c.E = L->E ? L->E + f * block : NULL;
    c.visited = L->visited ? L->visited + f * block : NULL;
    c.last_greedy = L->last_greedy ? L->last_greedy + f * rows : NULL;
    c.policy = L->policy ? L->policy + f * rows : NULL;
    c.trace_cell = L->trace_cell ? L->trace_cell + f * (size_t)L->trace_cap : NULL;
    c.trace_e = L->trace_e ? L->trace_e + f * (size_t)L->trace_cap : NULL;
    c.trace_stride = 1;
    c.trace_cap = L->trace_cap;
    return c;
}

/* -- counter-based variates (airjet_ctrl.randomness) ---------------------------------------- */
#define GOLDEN 0x9E3779B97F4A7C15ULL
#define DOMAIN_PERIOD 0x5D1C0A7E31A5F00DULL

static uint64_t mix64(uint64_t z) {
    z += GOLDEN;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

/* the head of (episode key, period): randomness._heads */
static uint64_t period_head(uint64_t key, int64_t period) { return mix64(key ^ mix64((uint64_t)period ^ DOMAIN_PERIOD)); }

/* agent's `width` variates of the period of `head`: randomness.agent_uniforms */
static void agent_variates(uint64_t head, size_t agent, int32_t width, double *u) {
    const uint64_t base = head + (uint64_t)agent * ((uint64_t)width * GOLDEN);
    int32_t j;
    for (j = 0; j < width; j++) u[j] = (double)(mix64(base + (uint64_t)(j + 1) * GOLDEN) >> 11) * (1.0 / 9007199254740992.0);
}

/* -- the broadcast-state controller (TabularController) ------------------------------------- */

/* TabularController._states of one run: the tile of (position, displacement since prev) */
static int64_t tile_state(const AjTabular *c, const double *obs, size_t r) {
    double x[4];
    int64_t index = 0;
    int32_t j;
    for (j = 0; j < c->n_pos; j++) {
        const double p = obs[c->pos[j]];
        x[j] = p;
        x[c->n_pos + j] = c->has_prev[r] ? p - c->prev[r * (size_t)c->n_pos + j] : 0.0;
    }
    for (j = 0; j < c->n_axes; j++) { /* TileCoding.cells_batch */
        double cell = floor((x[j] - c->low[j]) * c->scale[j]);
        if (cell != cell) cell = c->last[j];
        if (cell < 0) cell = 0;
        if (cell > c->last[j]) cell = c->last[j];
        index += (int64_t)cell * c->stride[j];
    }
    return index;
}

/* the actions a_run[i] (and explored flags) of run r's agents in state s, period k[r]'s variates */
static void choose_run(const AjLearners *L, const uint64_t *keys, const int64_t *k, size_t r, int64_t s,
                       double epsilon, int64_t *a_run, int32_t *explored) {
    const int32_t width = L->rule.n_actions + 2;
    const uint64_t head = period_head(keys[r], k[r]);
    double u[16];
    int32_t i;
    for (i = 0; i < L->n_agents; i++) {
        const size_t f = r * (size_t)L->n_agents + (size_t)i;
        AjCell cell = cell_of(L, f);
        int32_t x;
        agent_variates(head, (size_t)i, width, u);
        a_run[i] = aj_cell_choose(&L->rule, &cell, s, u, epsilon, &x);
        if (explored) explored[i] = x;
    }
}

AJ_EXPORT void airjet_tabular_act(AjTabular *c, const double *obs, const uint8_t *active, int32_t learning,
                                  int8_t *valves) {
    const AjLearners *L = c->L;
    const size_t A = (size_t)L->n_agents;
    size_t r;
    int32_t j, i;
    for (r = 0; r < (size_t)L->n_runs; r++) {
        const int moving = active ? active[r] != 0 : 1;
        const double *o = obs + r * (size_t)c->obs_width;
        if (moving && !c->pending[r]) { /* a pending run chose in learn, from this very state */
            const int64_t s = tile_state(c, o, r);
            choose_run(L, c->keys, c->k, r, s, learning ? L->rule.epsilon : 0.0, c->a + r * A, NULL);
            for (i = 0; i < (int32_t)A; i++) c->s[r * A + (size_t)i] = s;
        }
        if (moving) {
            c->pending[r] = 0;
            c->started[r] = 1;
            for (j = 0; j < c->n_pos; j++) c->prev[r * (size_t)c->n_pos + j] = o[c->pos[j]];
            c->has_prev[r] = 1;
            c->k[r] += 1;
        }
        for (i = 0; i < c->n_nozzles; i++) {
            const int64_t agent = c->agent_of_nozzle[i];
            valves[r * (size_t)c->n_nozzles + (size_t)i] = agent >= 0 ? (int8_t)(c->a[r * A + (size_t)agent] - 1) : 0;
        }
    }
}

AJ_EXPORT void airjet_tabular_learn(AjTabular *c, const double *rewards, const double *next_obs,
                                    const uint8_t *terminated, const uint8_t *truncated, const uint8_t *active,
                                    int32_t learning) {
    const AjLearners *L = c->L;
    const size_t A = (size_t)L->n_agents;
    int32_t explored[AJ_MAX_AGENTS];
    int64_t chosen[AJ_MAX_AGENTS];
    size_t r, i;
    int any = 0;
    if (!learning || A > AJ_MAX_AGENTS) return;
    for (r = 0; r < (size_t)L->n_runs; r++) any |= c->started[r] && (active ? active[r] != 0 : 1);
    if (!any) return; /* as the Python method: nothing moves, not even the traces */
    for (r = 0; r < (size_t)L->n_runs; r++) {
        const int stepped = c->started[r] && (active ? active[r] != 0 : 1);
        const int term = terminated[r] != 0;
        const int go_on = stepped && !term;
        const int64_t s_next = tile_state(c, next_obs + r * (size_t)c->obs_width, r);
        AjTransition tr;
        if (go_on) { /* the next actions, chosen before the update (Watkins needs them) */
            choose_run(L, c->keys, c->k, r, s_next, L->rule.epsilon, chosen, explored);
        } else {
            for (i = 0; i < A; i++) explored[i] = 0;
        }
        tr.r = rewards[r];
        tr.s_next = s_next;
        tr.discount = L->rule.gamma;
        tr.terminal = term;
        tr.option = 0;
        for (i = 0; i < A; i++) {
            const size_t f = r * A + i;
            AjCell cell = cell_of(L, f);
            tr.s = c->s[f];
            tr.a = c->a[f];
            if (L->rule.kind == AJ_QLAMBDA)
                aj_cell_update_qlambda(&L->rule, &cell, &tr, stepped, explored[i] && !term);
            else
                aj_cell_update(&L->rule, &cell, &tr, stepped);
        }
        if (go_on && !truncated[r]) {
            for (i = 0; i < A; i++) {
                c->s[r * A + i] = s_next;
                c->a[r * A + i] = chosen[i];
            }
            c->pending[r] = 1;
        } else {
            c->pending[r] = 0;
        }
        if (stepped && (term || truncated[r])) {
            for (i = 0; i < A; i++) {
                AjCell cell = cell_of(L, r * A + i);
                aj_cell_end_episode(&L->rule, &cell);
            }
            c->started[r] = 0;
        }
    }
}

/* -- the fully decentralized controller (OptionsController) --------------------------------- */

/* local.local_observations of agent i from one run's detectors */
static int64_t omega(const AjOptions *c, const uint8_t *det, size_t i) {
    int64_t o = 0;
    int32_t b;
    for (b = 0; b < 5; b++) {
        const int64_t d = c->view[i * 5 + (size_t)b];
        if (d >= 0 && det[d]) o += (int64_t)1 << b;
    }
    return o;
}

#define CLOSED_ACTION 1

/* np.argmax of a row: the first of equal maxima, the first NaN if any */
static int64_t first_argmax(const double *v, int32_t n) {
    int64_t best = 0;
    int32_t j;
    if (v[0] != v[0]) return 0;
    for (j = 1; j < n; j++) {
        if (v[j] != v[j]) return j;
        if (v[j] > v[best]) best = j;
    }
    return best;
}

AJ_EXPORT void airjet_options_act(AjOptions *c, const uint8_t *detectors, const uint8_t *active, int32_t learning,
                                  int8_t *valves) {
    const AjLearners *L = c->L;
    const size_t A = (size_t)L->n_agents;
    const int32_t width = L->rule.n_actions + 2;
    const double epsilon = learning ? L->rule.epsilon : 0.0;
    double u[16];
    size_t r, i;
    for (r = 0; r < (size_t)L->n_runs; r++) {
        const int moving = active ? active[r] != 0 : 1;
        const uint8_t *det = detectors + r * (size_t)c->n_detectors;
        uint64_t head = 0;
        int have_head = 0;
        if (!moving) { /* a run that does not step: valves closed, nothing else changes (an idle slot is free) */
            for (i = 0; i < A; i++) valves[r * A + i] = 0;
            continue;
        }
        for (i = 0; i < A; i++) {
            const size_t f = r * A + i;
            const int64_t o = omega(c, det, i);
            const int controlled = o != 0 && moving;
            const int changed = o != c->o[f] || !c->started[r];
            const int deciding = controlled && (!c->on_change || changed);
            int64_t act = CLOSED_ACTION;
            if (c->on_change && controlled && !changed) act = c->a_bar[f]; /* held */
            if (deciding) {
                AjCell cell = cell_of(L, f);
                int32_t x;
                if (!have_head) {
                    head = period_head(c->keys[r], c->k[r]);
                    have_head = 1;
                }
                agent_variates(head, i, width, u);
                act = aj_cell_choose(&L->rule, &cell, o, u, epsilon, &x);
                if (c->counts) {
                    c->counts[r * 5 + 1] += 1;
                    if (cell.E && first_argmax(cell.E + o * L->rule.n_actions, L->rule.n_actions) !=
                                      first_argmax(cell.Q + o * L->rule.n_actions, L->rule.n_actions))
                        c->counts[r * 5 + 2] += 1;
                }
                c->s_bar[f] = o;
                c->a_bar[f] = act;
                if (learning) { /* a new decision, learned when it ends */
                    c->held[f] = 1;
                    c->option[f] = 0;
                    c->r_bar[f] = 0.0;
                    c->g_bar[f] = 1.0;
                }
            }
            if (moving) {
                c->o[f] = o;
                c->a[f] = act;
            }
            valves[f] = (int8_t)(act - 1);
        }
        if (moving) {
            c->started[r] = 1;
            c->k[r] += 1;
            if (c->counts) c->counts[r * 5] += 1;
        }
    }
}

AJ_EXPORT void airjet_options_learn(AjOptions *c, const double *rewards, const uint8_t *next_detectors,
                                    const uint8_t *terminated, const uint8_t *truncated, const uint8_t *active,
                                    int32_t learning) {
    const AjLearners *L = c->L;
    const size_t A = (size_t)L->n_agents;
    const double gamma = L->rule.gamma;
    size_t r, i;
    for (r = 0; r < (size_t)L->n_runs; r++) {
        const int stepped = c->started[r] && (active ? active[r] != 0 : 1);
        const int term = terminated[r] != 0;
        const uint8_t *det = next_detectors + r * (size_t)c->n_detectors;
        if (!stepped) continue;
        if (learning) {
            const double reward = rewards[r];
            for (i = 0; i < A; i++) {
                const size_t f = r * A + i;
                int64_t now;
                int ends;
                if (!c->held[f]) continue;
                now = omega(c, det, i);
                /* eq. (16): the decision's return and discount gain this period */
                c->r_bar[f] = c->r_bar[f] + c->g_bar[f] * reward;
                c->g_bar[f] = c->g_bar[f] * gamma;
                c->option[f] = c->option[f] || now == 0;
                ends = now != 0;
                if (c->on_change) ends = ends && now != c->o[f];
                if (ends || term) {
                    AjCell cell = cell_of(L, f);
                    AjTransition tr;
                    tr.s = c->s_bar[f];
                    tr.a = c->a_bar[f];
                    tr.r = c->r_bar[f];
                    tr.s_next = now;
                    tr.discount = c->g_bar[f];
                    tr.terminal = term;
                    tr.option = c->option[f] != 0;
                    aj_cell_update(&L->rule, &cell, &tr, 1);
                    c->held[f] = 0;
                    if (c->counts) {
                        c->counts[r * 5 + 3] += 1;
                        c->counts[r * 5 + 4] += tr.s == now && !term;
                    }
                }
            }
        }
        if (term || truncated[r]) { /* decisions still held at a time limit are dropped */
            for (i = 0; i < A; i++) c->held[r * A + i] = 0;
            c->started[r] = 0;
        }
    }
}
