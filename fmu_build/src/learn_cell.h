/*
 * One learning cell: the tables and the update of one independent agent, in C99 with fixed
 * sizes, no heap and no libm (a cell's firmware compiles it as it is).
 *
 * The Python classes of airjet_ctrl.learners are the reference: every function here gives
 * their numbers bit for bit (the same operations in the same order, compiled with
 * -ffp-contract=off), which tests/test_native_learners.py checks for every learner and
 * variant.  learn_batch.c loops these functions over the agents and runs of a batch.
 */
#ifndef AIRJET_LEARN_CELL_H
#define AIRJET_LEARN_CELL_H

#include <stddef.h>
#include <stdint.h>

/* The most actions a learner has (the variates of a choice: AJ_MAX_ACTIONS + 2). */
#define AJ_MAX_ACTIONS 8

/* The learners (airjet_ctrl.learners: kind). */
enum { AJ_Q = 0, AJ_HYSTERETIC = 1, AJ_QLAMBDA = 2, AJ_SOAN = 3, AJ_DISTRIBUTED_Q = 4 };
/* SOaNRule.option */
enum { AJ_OPTION_COUNT = 0, AJ_OPTION_SKIP_FREQUENCY = 1, AJ_OPTION_NEUTRAL = 2 };

/* A learner's settings: LearnerConfig, HystereticQ.beta and SOaNRule, as numbers. */
typedef struct {
    int32_t kind;
    int32_t n_states, n_actions;
    double alpha, gamma, epsilon, lam, trace_threshold;
    double beta;            /* hysteretic: rate of the decreases */
    int32_t farsighted;     /* SOaN frequency: 0 myopic, 1 farsighted */
    int32_t target_swung;   /* SOaN target: 1 swung (E), 0 optimistic (Qmax) */
    int32_t new_max_restart;
    int32_t evaluation_swing;
    int32_t option;         /* AJ_OPTION_* */
    int32_t qmax_init_q0;   /* 1: Qmax starts at Q0 (every pair seen) */
    double alpha_f, alpha_max, tol, swing_threshold;
} AjRule;

/* One agent's tables: each points at the agent's (n_states x n_actions) block (row-major), or
 * is NULL where the learner has no such table.  The traces (Watkins Q(lambda)) are the agent's
 * trace_cap entries, entry t at trace_cell[t * trace_stride] (1 for the batch's rows of one
 * agent each), newest last, each the pair's cell index s * n_actions + a within the agent's block. */
typedef struct {
    double *Q, *Qmax, *F, *E;
    uint8_t *visited;
    int64_t *last_greedy; /* SOaN: the kept greedy action of each state (-1: none) */
    int64_t *policy;      /* distributed Q: the policy of each state (-1: none) */
    int64_t *trace_cell;
    double *trace_e;
    size_t trace_stride;
    int32_t trace_cap;
} AjCell;

/* One transition of a cell: s, a -> s_next with return r and discount; terminal: no bootstrap;
 * option: the transition passed through a non-controlled observation (eq. 17; SOaN only). */
typedef struct {
    int64_t s, a, s_next;
    double r, discount;
    int32_t terminal, option;
} AjTransition;

/* Epsilon-greedy choice in state s from the variates u[0 .. n_actions + 1] (ties, the
 * exploration test, the random action); *explored: the action is not a greedy one. */
int64_t aj_cell_choose(const AjRule *rule, AjCell *cell, int64_t s, const double *u, double epsilon,
                       int32_t *explored);

/* The update of one transition (every learner but Watkins Q(lambda)); returns the TD error.
 * stepped = 0: the agent does not learn this period (its pair is written back unchanged, as the
 * masked Python update does). */
double aj_cell_update(const AjRule *rule, AjCell *cell, const AjTransition *tr, int32_t stepped);

/* Watkins Q(lambda)'s update of one transition, eq. (11): the trace buffer shifts, every live
 * pair learns, the traces decay and are cut (terminal, or next_explored: the next action explores). */
double aj_cell_update_qlambda(const AjRule *rule, AjCell *cell, const AjTransition *tr, int32_t stepped,
                              int32_t next_explored);

/* Forget the traces (the end of an episode). */
void aj_cell_end_episode(const AjRule *rule, AjCell *cell);

/* -- counter-based variates (airjet_ctrl.randomness) ---------------------------------------- */

/* SplitMix64's finalizer (randomness.mix64) */
uint64_t aj_mix64(uint64_t z);

/* The key of the episode named by the words (randomness.episode_key; each word < 2^64). */
uint64_t aj_episode_key(const uint64_t *words, int32_t n_words);

/* The variates of one period of one episode: the head is drawn once, when a first agent decides. */
typedef struct {
    uint64_t key;    /* the episode's key */
    int64_t period;  /* the period within the episode (0 at its first decision) */
    uint64_t head;
    int32_t have_head;
} AjDraw;

/* Agent `agent`'s `width` variates of the period (randomness.agent_uniforms). */
void aj_agent_variates(AjDraw *draw, uint64_t agent, int32_t width, double *u);

/* -- one agent in the controlled / non-controlled framework (local.OptionsController) ------- */

/* Local observations: omega = b0 + 2 b1 + 4 b2 + 8 b3 + 16 b4 (0: non-controlled). */
#define AJ_CLOSED_ACTION 1 /* action 1 is the closed valve: command = action - 1 */

/* One agent's bookkeeping of eqs. (15)-(16): the last period's observation and action, and the
 * decision held (a_bar in s_bar, not yet learned) with its return r_bar and discount g_bar so far;
 * option: it passed through a non-controlled observation (eq. 17). */
typedef struct {
    int32_t o, a;
    int32_t s_bar, a_bar;
    double r_bar, g_bar;
    uint8_t held, option;
} AjDecision;

/* One agent's act in observation o (local.OptionsController.act_local_batch): first: the
 * episode's first period; on_change: the decision rule "on-change" (else "every-period").  A
 * controlled agent that decides draws its variates from draw / agent.  Returns the action;
 * *decided: a new decision was made. */
int64_t aj_cell_option_act(const AjRule *rule, AjCell *cell, AjDecision *d, int64_t o, int32_t first,
                           int32_t on_change, int32_t learning, AjDraw *draw, uint64_t agent, int32_t *decided);

/* One agent's learning after a period (local.OptionsController.learn_local_batch): the reward,
 * the next observation now, terminal.  Eq. (16) accumulates the held decision's return; it is
 * learned (eq. 14, or eq. 17 after an option) when it ends.  Returns 1 if it was learned, with
 * its transition in *tr (if not NULL). */
int32_t aj_cell_option_learn(const AjRule *rule, AjCell *cell, AjDecision *d, int64_t now, double reward,
                             int32_t terminal, int32_t on_change, AjTransition *tr);

#endif
