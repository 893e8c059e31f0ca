/*
 * A learning cell of the smart surface (section 5.1 of the seed paper): one nozzle, its five
 * detectors and its processing unit, learning its valve's policy online, alone.
 *
 * The learning itself is learn_cell.c's, the very functions the training path of AirJet runs
 * for every agent of every run (learn_batch.c); this file only holds one cell's tables in fixed
 * arrays and sequences its period.  C99, freestanding: no heap, no libm, no floating-point
 * environment assumed (compile with -ffp-contract=off: the reference's bits need it).
 *
 * One period, one call: aj_learning_cell_period(cell, bits, reward, flags).
 *   bits    the cell's five detector bits at the start of the period: b0 + 2 b1 + ... + 16 b4,
 *           b_k = 1 when the k-th detector of its view (ordered along the nozzle's +axis) is
 *           covered (only the low 5 bits are read);
 *   reward  the broadcast scalar reward of the period that just ended (ignored at a start);
 *   flags   AJ_CELL_START: the first period of an episode (nothing is learned; a new episode key);
 *           AJ_CELL_END: the period that just ended closed the episode (terminal or time limit:
 *           the cell learns from it, then stays closed until the next start);
 *           AJ_CELL_TERMINAL with END: the end is a terminal state (no bootstrap).
 * It returns the valve command for the coming period: -1 blows towards -axis, 0 closed, +1
 * towards +axis.  An episode of T periods is T + 1 calls: a start, T - 1 plain periods and an end.
 */
#ifndef AIRJET_LEARNING_CELL_H
#define AIRJET_LEARNING_CELL_H

#include <stdint.h>

#include "learn_cell.h"

#define AJ_CELL_STATES 32 /* local observations omega */
#define AJ_CELL_ACTIONS 3 /* -1, 0, +1 */
#define AJ_CELL_PAIRS (AJ_CELL_STATES * AJ_CELL_ACTIONS)
#define AJ_CELL_MAX_KEY_WORDS 2

enum { AJ_CELL_START = 1, AJ_CELL_END = 2, AJ_CELL_TERMINAL = 4 };

typedef struct {
    /* settings (aj_learning_cell_init); the rule is the caller's (const: in a firmware, in flash) */
    const AjRule *rule;
    uint32_t agent;    /* the cell's index on the surface (its share of each period's variates) */
    uint8_t on_change; /* the decision rule: 1 "on-change", 0 "every-period" */
    uint8_t learning;  /* 1: explore and learn; 0: greedy, tables frozen */
    uint8_t started;   /* the episode: acted at least once */
    uint8_t n_key_words;
    uint64_t key_words[AJ_CELL_MAX_KEY_WORDS]; /* an episode's key: episode_key(words..., episode) */
    uint64_t episode;  /* the next episode's number */
    AjDraw draw;       /* the episode's key and the period */
    AjDecision decision;
    /* the tables (those the rule's learner does not use stay untouched) */
    double Q[AJ_CELL_PAIRS], Qmax[AJ_CELL_PAIRS], F[AJ_CELL_PAIRS], E[AJ_CELL_PAIRS];
    uint8_t visited[AJ_CELL_PAIRS];
    int64_t greedy[AJ_CELL_STATES]; /* SOaN: the kept greedy action; distributed Q: the policy (-1: none) */
} AjLearningCell;

/* Settings and tables of a fresh cell: every table at its start (q0 for Q and Qmax, F = f0, E
 * evaluated from them; nothing visited; no kept action), episode 0 next.  The cell keeps the
 * pointer `rule`: the rule must outlive it.  key_words: the words that name the episodes
 * before the episode's number (AirJet's `train`: the seed; `table1`: the seed and the run).
 * Returns 0, or -1 when the rule is not a cell's (its sizes, the learner, or too many words). */
int32_t aj_learning_cell_init(AjLearningCell *cell, const AjRule *rule, double q0, double f0, int32_t on_change,
                              int32_t learning, uint32_t agent, const uint64_t *key_words, int32_t n_key_words);

/* The cell's tables as learn_cell.c sees them. */
AjCell aj_learning_cell_tables(AjLearningCell *cell);

/* One period (above): the valve command, -1, 0 or +1. */
int8_t aj_learning_cell_period(AjLearningCell *cell, uint8_t bits, double reward, uint8_t flags);

#endif
