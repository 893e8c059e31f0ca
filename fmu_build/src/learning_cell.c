/* A learning cell (learning_cell.h): one agent's tables in fixed arrays, and its period. */
#include "learning_cell.h"

int32_t aj_learning_cell_init(AjLearningCell *cell, const AjRule *rule, double q0, double f0, int32_t on_change,
                              int32_t learning, uint32_t agent, const uint64_t *key_words, int32_t n_key_words) {
    int32_t j;
    if (rule->n_states != AJ_CELL_STATES || rule->n_actions != AJ_CELL_ACTIONS) return -1;
    if (rule->kind == AJ_QLAMBDA || rule->kind < AJ_Q || rule->kind > AJ_DISTRIBUTED_Q) return -1;
    if (n_key_words < 0 || n_key_words > AJ_CELL_MAX_KEY_WORDS) return -1;
    cell->rule = rule;
    cell->on_change = on_change != 0;
    cell->learning = learning != 0;
    cell->agent = agent;
    for (j = 0; j < AJ_CELL_MAX_KEY_WORDS; j++) cell->key_words[j] = j < n_key_words ? key_words[j] : 0;
    cell->n_key_words = (uint8_t)n_key_words;
    cell->episode = 0;
    cell->draw.key = 0, cell->draw.period = 0, cell->draw.have_head = 0, cell->draw.head = 0;
    cell->started = 0;
    cell->decision.o = 0, cell->decision.a = AJ_CLOSED_ACTION, cell->decision.s_bar = 0, cell->decision.a_bar = 0;
    cell->decision.r_bar = 0.0, cell->decision.g_bar = 0.0, cell->decision.held = 0, cell->decision.option = 0;
    for (j = 0; j < AJ_CELL_PAIRS; j++) {
        cell->Q[j] = q0, cell->Qmax[j] = q0, cell->F[j] = f0;
        /* E = SOaN._evaluate(F, Qmax, Q), as the Python class starts it */
        cell->E[j] = rule->evaluation_swing ? q0 : f0 * q0 + (1 - f0) * q0;
        cell->visited[j] = 0;
    }
    for (j = 0; j < AJ_CELL_STATES; j++) cell->greedy[j] = -1;
    return 0;
}

AjCell aj_learning_cell_tables(AjLearningCell *cell) {
    AjCell c;
    const int32_t soan = cell->rule->kind == AJ_SOAN;
    c.Q = cell->Q;
    c.Qmax = soan ? cell->Qmax : 0;
    c.F = soan ? cell->F : 0;
    c.E = soan ? cell->E : 0;
    c.visited = soan ? cell->visited : 0;
    c.last_greedy = soan ? cell->greedy : 0;
    c.policy = cell->rule->kind == AJ_DISTRIBUTED_Q ? cell->greedy : 0;
    c.trace_cell = 0, c.trace_e = 0, c.trace_stride = 1, c.trace_cap = 0;
    return c;
}

int8_t aj_learning_cell_period(AjLearningCell *cell, uint8_t bits, double reward, uint8_t flags) {
    AjCell tables = aj_learning_cell_tables(cell);
    const int64_t o = (int64_t)(bits & 31u);
    int64_t action;
    int32_t decided;
    if (flags & AJ_CELL_START) { /* a new episode: its key, period 0, no decision held */
        /* episode_key(words..., episode): the episode's number is the last word */
        cell->draw.key = aj_mix64(aj_episode_key(cell->key_words, cell->n_key_words) ^ aj_mix64(cell->episode++));
        cell->draw.period = 0;
        cell->started = 0;
        cell->decision.held = 0;
    } else if (cell->started) { /* the period that ended: learn it (OptionsController.learn_local_batch) */
        const int32_t end = (flags & AJ_CELL_END) != 0, terminal = end && (flags & AJ_CELL_TERMINAL) != 0;
        if (cell->learning) aj_cell_option_learn(cell->rule, &tables, &cell->decision, o, reward, terminal,
                                                 cell->on_change, 0);
        if (end) { /* a decision still held at a time limit is dropped */
            cell->decision.held = 0;
            cell->started = 0;
            return 0;
        }
    } else {
        return 0; /* ended, or never started: closed until the next start */
    }
    cell->draw.have_head = 0;
    action = aj_cell_option_act(cell->rule, &tables, &cell->decision, o, !cell->started, cell->on_change,
                                cell->learning, &cell->draw, (uint64_t)cell->agent, &decided);
    cell->started = 1;
    cell->draw.period += 1;
    return (int8_t)(action - 1);
}
