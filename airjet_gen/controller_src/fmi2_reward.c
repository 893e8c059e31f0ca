/*
 * The conveying task's reward as an FMI 2.0 co-simulation FMU (AirJetReward): eq. (13) of the paper
 * and the episode's end from the plant's x and y, broadcast to the learning cells of the
 * one-FMU-per-cell loop (fmi2_cell.c).
 *
 * Each fmi2DoStep takes the sample set before it and outputs, for the next exchange, whether the
 * cells' period call is due (`call`), its `flags` (start 1, end 2, terminal 4: learning_cell.h) and
 * the `reward` of the period that ended: the episode's clock of conveying_episode.h, the one the
 * surface's learning FMU runs.  Parameter: `max_periods`, the episode's time limit.
 */
#define KIND_MAGIC 0x414c5257u /* "ALRW" */
#define AIRJET_SHELL "fmi2_shell.h"
#include "reward_kind.h"
