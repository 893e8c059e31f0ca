/*
 * One learning cell (learn_cell.h): epsilon-greedy choice and the updates of Q-learning
 * (eq. 10), hysteretic Q-learning, Watkins Q(lambda) (eq. 11), SOaN in each named variant and
 * distributed Q-learning; the counter-based variates; one agent's bookkeeping in the options
 * framework.  Each function follows the numpy code of airjet_ctrl.learners, .randomness and
 * .local operation by operation, so that both give the same bits.
 */
#include "learn_cell.h"

/* np.maximum: NaN propagates. */
static double max2(double a, double b) { return (a >= b || a != a) ? a : b; }

/* learners.row_max of one row */
static double row_max(const double *v, int32_t n) {
    double best = v[0];
    int32_t j;
    for (j = 1; j < n; j++) best = max2(best, v[j]);
    return best;
}

/* learners.row_argmax of one row: the first of equal maxima */
static int64_t row_argmax(const double *v, int32_t n) {
    double best = v[0];
    int64_t idx = 0;
    int32_t j;
    for (j = 1; j < n; j++) {
        if (v[j] > best) idx = j;
        best = max2(best, v[j]);
    }
    return idx;
}

/* SOaN's evaluation E of one pair (SOaN._evaluate) */
static double soan_evaluate(const AjRule *rule, double f, double qmax, double q) {
    if (!rule->evaluation_swing) return f * qmax + (1 - f) * q;
    return f >= rule->swing_threshold ? qmax : q;
}

/* the greedy action in s (equal maxima broken by the variates u_ties) and the tied mask */
static int64_t select_greedy(const AjRule *rule, AjCell *cell, int64_t s, const double *u_ties, uint8_t *tied) {
    const int32_t nA = rule->n_actions;
    const double *v = (rule->kind == AJ_SOAN ? cell->E : cell->Q) + s * nA;
    double masked[AJ_MAX_ACTIONS];
    const double best = row_max(v, nA);
    int32_t j;
    int64_t fresh;
    if (rule->kind == AJ_SOAN) {
        const double floor_ = best - rule->tol;
        int64_t prev = cell->last_greedy[s], greedy;
        for (j = 0; j < nA; j++) tied[j] = v[j] >= floor_;
        for (j = 0; j < nA; j++) masked[j] = tied[j] ? u_ties[j] : -1.0;
        fresh = row_argmax(masked, nA);
        greedy = (prev >= 0 && tied[prev]) ? prev : fresh;
        cell->last_greedy[s] = greedy;
        return greedy;
    }
    for (j = 0; j < nA; j++) tied[j] = v[j] == best;
    for (j = 0; j < nA; j++) masked[j] = tied[j] ? u_ties[j] : -1.0;
    fresh = row_argmax(masked, nA);
    if (rule->kind == AJ_DISTRIBUTED_Q && cell->policy[s] >= 0) {
        const int64_t pi = cell->policy[s];
        for (j = 0; j < nA; j++) tied[j] = j == pi; /* the policy's action alone is greedy */
        return pi;
    }
    return fresh;
}

int64_t aj_cell_choose(const AjRule *rule, AjCell *cell, int64_t s, const double *u, double epsilon,
                       int32_t *explored) {
    const int32_t nA = rule->n_actions;
    uint8_t tied[AJ_MAX_ACTIONS];
    int64_t greedy = select_greedy(rule, cell, s, u, tied), action, random_action;
    if (epsilon <= 0) {
        *explored = 0;
        return greedy;
    }
    random_action = (int64_t)(u[nA + 1] * nA);
    if (random_action > nA - 1) random_action = nA - 1;
    action = u[nA] < epsilon ? random_action : greedy;
    *explored = !tied[action];
    return action;
}

/* the bootstrap discount * max_b X(s_next, b), 0 at a terminal transition */
static double bootstrap(const AjRule *rule, const double *table, const AjTransition *tr) {
    if (tr->terminal) return 0.0;
    return tr->discount * row_max(table + tr->s_next * rule->n_actions, rule->n_actions);
}

/* SOaN.kept_greedy of one state: the kept greedy action while it ties the maximum of E, else the
 * first action of largest E */
static int64_t kept_greedy(const AjRule *rule, const AjCell *cell, int64_t s) {
    const int32_t nA = rule->n_actions;
    const double *v = cell->E + s * nA;
    const double floor_ = row_max(v, nA) - rule->tol;
    const int64_t prev = cell->last_greedy[s];
    int32_t j;
    if (prev >= 0 && v[prev] >= floor_) return prev;
    for (j = 0; j < nA; j++)
        if (v[j] >= floor_) return j;
    return 0; /* NaN values: row_argmax of an all-false mask */
}

static double update_soan(const AjRule *rule, AjCell *cell, const AjTransition *tr) {
    const int32_t nA = rule->n_actions;
    const int64_t c = tr->s * nA + tr->a;
    const double boot_q = bootstrap(rule, cell->Q, tr);
    const double boot_max = bootstrap(rule, rule->target_swung ? cell->E : cell->Qmax, tr);
    const double q0 = cell->Q[c];
    const double delta = tr->r + boot_q - q0;
    const double q = q0 + rule->alpha * delta;
    const double t = tr->r + boot_max;
    const double qmax = cell->Qmax[c];
    const int32_t seen = rule->qmax_init_q0 ? 1 : cell->visited[c] != 0;
    const int32_t hit = !seen || t >= qmax - rule->tol;
    const double f0 = cell->F[c];
    double f, qmax_new;
    uint8_t visited = 1;
    if (!rule->farsighted) {
        f = f0 + rule->alpha_f * ((double)hit - f0);
    } else {
        double ahead = 1.0;
        if (!tr->terminal) ahead = cell->F[tr->s_next * nA + kept_greedy(rule, cell, tr->s_next)];
        f = f0 + rule->alpha_f * ((hit ? ahead : 0.0) - f0);
    }
    if (rule->new_max_restart && (!seen || t > qmax + rule->tol)) f = 1.0;
    qmax_new = !seen ? t : (t > qmax ? qmax + rule->alpha_max * (t - qmax) : qmax);
    if (tr->option && rule->option != AJ_OPTION_COUNT) {
        f = f0;
        if (rule->option == AJ_OPTION_NEUTRAL) {
            qmax_new = qmax;
            visited = cell->visited[c];
        }
    }
    cell->Q[c] = q;
    cell->Qmax[c] = qmax_new;
    cell->F[c] = f;
    cell->visited[c] = visited;
    cell->E[c] = soan_evaluate(rule, f, qmax_new, q);
    return delta;
}

static double update_distributed(const AjRule *rule, AjCell *cell, const AjTransition *tr, int32_t stepped) {
    const int32_t nA = rule->n_actions;
    const int64_t c = tr->s * nA + tr->a;
    const double q = cell->Q[c];
    const double best = row_max(cell->Q + tr->s * nA, nA);
    const double t = tr->r + bootstrap(rule, cell->Q, tr);
    const int32_t raise_ = stepped && t > q;
    cell->Q[c] = raise_ ? t : q;
    if (raise_ && t > best) cell->policy[tr->s] = tr->a; /* max_b Q(s, b) rose: the policy follows */
    return t - q;
}

double aj_cell_update(const AjRule *rule, AjCell *cell, const AjTransition *tr, int32_t stepped) {
    const int64_t c = tr->s * rule->n_actions + tr->a;
    double q, delta, step;
    switch (rule->kind) {
    case AJ_SOAN:
        return stepped ? update_soan(rule, cell, tr) : 0.0;
    case AJ_DISTRIBUTED_Q:
        return update_distributed(rule, cell, tr, stepped);
    default: /* Q-learning and hysteretic */
        q = cell->Q[c];
        delta = tr->r + bootstrap(rule, cell->Q, tr) - q;
        step = (rule->kind == AJ_HYSTERETIC && !(delta >= 0) ? rule->beta : rule->alpha) * delta;
        cell->Q[c] = q + (stepped ? step : 0.0);
        return delta;
    }
}

double aj_cell_update_qlambda(const AjRule *rule, AjCell *cell, const AjTransition *tr, int32_t stepped,
                              int32_t next_explored) {
    const size_t w = cell->trace_stride;
    const int32_t cap = cell->trace_cap;
    const int64_t c = tr->s * rule->n_actions + tr->a;
    const double delta = tr->r + bootstrap(rule, cell->Q, tr) - cell->Q[c];
    const double step = stepped ? rule->alpha * delta : 0.0;
    const double decay = tr->discount * rule->lam;
    int32_t t;
    for (t = 0; t + 1 < cap; t++) { /* the oldest pair leaves (its trace is 0) */
        cell->trace_cell[t * w] = cell->trace_cell[(t + 1) * w];
        cell->trace_e[t * w] = cell->trace_e[(t + 1) * w];
    }
    cell->trace_cell[(cap - 1) * w] = c;
    cell->trace_e[(cap - 1) * w] = stepped ? 1.0 : 0.0;
    for (t = 0; t < cap; t++) { /* oldest first */
        double *q = cell->Q + cell->trace_cell[t * w];
        *q = *q + step * cell->trace_e[t * w];
    }
    for (t = 0; t < cap; t++) {
        double e = cell->trace_e[t * w] * decay;
        if (tr->terminal || next_explored || e < rule->trace_threshold) e = 0.0;
        cell->trace_e[t * w] = e;
    }
    return delta;
}

void aj_cell_end_episode(const AjRule *rule, AjCell *cell) {
    int32_t t;
    if (rule->kind != AJ_QLAMBDA) return;
    for (t = 0; t < cell->trace_cap; t++) cell->trace_e[t * cell->trace_stride] = 0.0;
}

/* -- counter-based variates ---------------------------------------------------------------- */
#define AJ_GOLDEN 0x9E3779B97F4A7C15ULL
#define AJ_DOMAIN_PERIOD 0x5D1C0A7E31A5F00DULL
#define AJ_KEY_SEED 0x243F6A8885A308D3ULL

uint64_t aj_mix64(uint64_t z) {
    z += AJ_GOLDEN;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

uint64_t aj_episode_key(const uint64_t *words, int32_t n_words) {
    uint64_t h = AJ_KEY_SEED;
    int32_t j;
    for (j = 0; j < n_words; j++) h = aj_mix64(h ^ aj_mix64(words[j])); /* a word < 2^64: its high part is 0 */
    return h;
}

void aj_agent_variates(AjDraw *draw, uint64_t agent, int32_t width, double *u) {
    uint64_t base;
    int32_t j;
    if (!draw->have_head) { /* randomness._heads */
        draw->head = aj_mix64(draw->key ^ aj_mix64((uint64_t)draw->period ^ AJ_DOMAIN_PERIOD));
        draw->have_head = 1;
    }
    base = draw->head + agent * ((uint64_t)width * AJ_GOLDEN);
    for (j = 0; j < width; j++)
        u[j] = (double)(aj_mix64(base + (uint64_t)(j + 1) * AJ_GOLDEN) >> 11) * (1.0 / 9007199254740992.0);
}

/* -- one agent in the options framework ---------------------------------------------------- */
int64_t aj_cell_option_act(const AjRule *rule, AjCell *cell, AjDecision *d, int64_t o, int32_t first,
                           int32_t on_change, int32_t learning, AjDraw *draw, uint64_t agent, int32_t *decided) {
    const int32_t controlled = o != 0;
    const int32_t changed = o != d->o || first;
    int64_t act = AJ_CLOSED_ACTION; /* non-controlled: the valve stays closed (section 5.2) */
    *decided = controlled && (!on_change || changed);
    if (on_change && controlled && !changed) act = d->a_bar; /* held */
    if (*decided) {
        double u[AJ_MAX_ACTIONS + 2];
        int32_t explored;
        aj_agent_variates(draw, agent, rule->n_actions + 2, u);
        act = aj_cell_choose(rule, cell, o, u, learning ? rule->epsilon : 0.0, &explored);
        d->s_bar = (int32_t)o;
        d->a_bar = (int32_t)act;
        if (learning) { /* a new decision, learned when it ends */
            d->held = 1;
            d->option = 0;
            d->r_bar = 0.0;
            d->g_bar = 1.0;
        }
    }
    d->o = (int32_t)o;
    d->a = (int32_t)act;
    return act;
}

int32_t aj_cell_option_learn(const AjRule *rule, AjCell *cell, AjDecision *d, int64_t now, double reward,
                             int32_t terminal, int32_t on_change, AjTransition *tr) {
    AjTransition t;
    int32_t ends;
    if (!d->held) return 0;
    /* eq. (16): the decision's return and discount gain this period */
    d->r_bar = d->r_bar + d->g_bar * reward;
    d->g_bar = d->g_bar * rule->gamma;
    d->option = d->option || now == 0;
    ends = now != 0;
    if (on_change) ends = ends && now != d->o;
    if (!ends && !terminal) return 0;
    t.s = d->s_bar;
    t.a = d->a_bar;
    t.r = d->r_bar;
    t.s_next = now;
    t.discount = d->g_bar;
    t.terminal = terminal;
    t.option = d->option != 0;
    aj_cell_update(rule, cell, &t, 1);
    d->held = 0;
    if (tr) *tr = t;
    return 1;
}
