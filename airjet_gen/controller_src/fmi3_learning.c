/*
 * The FMI 3.0 co-simulation wrapper of the surface's learning cells (AirJetLearningController, FMI 3.0):
 * the run, the timing and the tables of fmi2_learning.c (read its header comment), with FMI 3.0's
 * arrays: the inputs x, y (Float64, m) and sensor (Boolean[D]), the outputs valve (Int8[M]), reward,
 * done and episode, the parameters learning, seed, max_periods, tables_in, tables_out.  They connect
 * name to name with the plant FMU's FMI 3.0 build (valve and sensor as arrays).
 */
#define KIND_MAGIC 0x414c3333u /* "AL33" */
#define AIRJET_SHELL "fmi3_shell.h"
#include "learning_surface.h"
