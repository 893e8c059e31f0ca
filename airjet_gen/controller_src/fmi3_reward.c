/*
 * The conveying task's reward as an FMI 3.0 co-simulation FMU (AirJetReward, FMI 3.0): the reward, the call and
 * the flags of fmi2_reward.c (read its header comment) with FMI 3.0's types: the inputs x, y (Float64, m), the
 * outputs reward (Float64), call and done (Boolean), flags (Int32), the parameter max_periods (Int32).
 */
#define KIND_MAGIC 0x414c5233u /* "ALR3" */
#define AIRJET_SHELL "fmi3_shell.h"
#include "reward_kind.h"
