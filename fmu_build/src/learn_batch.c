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
#include "learning_cell.h"

#define AJ_EXPORT __attribute__((visibility("default")))

/* The version of the structures below: airjet_ctrl.native uses the library only if it knows it. */
#define AIRJET_LEARN_VERSION 3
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
    AjDraw draw;
    double u[16];
    int32_t i;
    draw.key = keys[r], draw.period = k[r], draw.have_head = 0;
    for (i = 0; i < L->n_agents; i++) {
        const size_t f = r * (size_t)L->n_agents + (size_t)i;
        AjCell cell = cell_of(L, f);
        int32_t x;
        aj_agent_variates(&draw, (uint64_t)i, width, u);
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

/* agent f's bookkeeping, out of and back into the controller's arrays */
static AjDecision load_decision(const AjOptions *c, size_t f) {
    AjDecision d; /* observations and actions are < 2^31 (32 observations, at most AJ_MAX_ACTIONS actions) */
    d.o = (int32_t)c->o[f], d.a = (int32_t)c->a[f], d.s_bar = (int32_t)c->s_bar[f], d.a_bar = (int32_t)c->a_bar[f];
    d.r_bar = c->r_bar[f], d.g_bar = c->g_bar[f];
    d.held = c->held[f], d.option = c->option[f];
    return d;
}

static void store_decision(AjOptions *c, size_t f, const AjDecision *d) {
    c->o[f] = d->o, c->a[f] = d->a, c->s_bar[f] = d->s_bar, c->a_bar[f] = d->a_bar;
    c->r_bar[f] = d->r_bar, c->g_bar[f] = d->g_bar;
    c->held[f] = d->held, c->option[f] = d->option;
}

AJ_EXPORT void airjet_options_act(AjOptions *c, const uint8_t *detectors, const uint8_t *active, int32_t learning,
                                  int8_t *valves) {
    const AjLearners *L = c->L;
    const size_t A = (size_t)L->n_agents;
    size_t r, i;
    for (r = 0; r < (size_t)L->n_runs; r++) {
        const uint8_t *det = detectors + r * (size_t)c->n_detectors;
        AjDraw draw;
        if (active && !active[r]) { /* a run that does not step: valves closed, nothing else changes (an idle slot is free) */
            for (i = 0; i < A; i++) valves[r * A + i] = 0;
            continue;
        }
        draw.key = c->keys[r], draw.period = c->k[r], draw.have_head = 0;
        for (i = 0; i < A; i++) {
            const size_t f = r * A + i;
            const int64_t o = omega(c, det, i);
            AjCell cell = cell_of(L, f);
            AjDecision d = load_decision(c, f);
            int32_t decided;
            const int64_t act = aj_cell_option_act(&L->rule, &cell, &d, o, !c->started[r], c->on_change, learning,
                                                   &draw, (uint64_t)i, &decided);
            store_decision(c, f, &d);
            if (decided && c->counts) {
                c->counts[r * 5 + 1] += 1;
                if (cell.E && first_argmax(cell.E + o * L->rule.n_actions, L->rule.n_actions) !=
                                  first_argmax(cell.Q + o * L->rule.n_actions, L->rule.n_actions))
                    c->counts[r * 5 + 2] += 1;
            }
            valves[f] = (int8_t)(act - 1);
        }
        c->started[r] = 1;
        c->k[r] += 1;
        if (c->counts) c->counts[r * 5] += 1;
    }
}

AJ_EXPORT void airjet_options_learn(AjOptions *c, const double *rewards, const uint8_t *next_detectors,
                                    const uint8_t *terminated, const uint8_t *truncated, const uint8_t *active,
                                    int32_t learning) {
    const AjLearners *L = c->L;
    const size_t A = (size_t)L->n_agents;
    size_t r, i;
    for (r = 0; r < (size_t)L->n_runs; r++) {
        const int stepped = c->started[r] && (active ? active[r] != 0 : 1);
        const int term = terminated[r] != 0;
        const uint8_t *det = next_detectors + r * (size_t)c->n_detectors;
        if (!stepped) continue;
        if (learning) {
            for (i = 0; i < A; i++) {
                const size_t f = r * A + i;
                AjCell cell;
                AjDecision d;
                AjTransition tr;
                int64_t now;
                if (!c->held[f]) continue;
                now = omega(c, det, i);
                cell = cell_of(L, f);
                d = load_decision(c, f);
                if (aj_cell_option_learn(&L->rule, &cell, &d, now, rewards[r], term, c->on_change, &tr) &&
                    c->counts) {
                    c->counts[r * 5 + 3] += 1;
                    c->counts[r * 5 + 4] += tr.s == now && !term;
                }
                store_decision(c, f, &d);
            }
        }
        if (term || truncated[r]) { /* decisions still held at a time limit are dropped */
            for (i = 0; i < A; i++) c->held[r * A + i] = 0;
            c->started[r] = 0;
        }
    }
}

/* -- one learning cell (learning_cell.c), for the tests and the bindings ----------------- */
AJ_EXPORT size_t airjet_cell_size(void) { return sizeof(AjLearningCell); }
AJ_EXPORT int32_t airjet_cell_init(AjLearningCell *cell, const AjRule *rule, double q0, double f0, int32_t on_change,
                                   int32_t learning, uint32_t agent, const uint64_t *key_words, int32_t n_key_words) {
    return aj_learning_cell_init(cell, rule, q0, f0, on_change, learning, agent, key_words, n_key_words);
}
AJ_EXPORT int8_t airjet_cell_period(AjLearningCell *cell, uint8_t bits, double reward, uint8_t flags) {
    return aj_learning_cell_period(cell, bits, reward, flags);
}
AJ_EXPORT uint64_t airjet_episode_key(const uint64_t *words, int32_t n_words) { return aj_episode_key(words, n_words); }
