/*
 * One learning cell as an FMI 3.0 co-simulation FMU (AirJetLearningCell, FMI 3.0): the cell of fmi2_cell.c (read
 * its header comment for the timing) with FMI 3.0's types: the inputs bit_1 .. bit_5 and call (Boolean), reward
 * (Float64) and flags (Int32), the output valve (Int8) and done (Boolean), the parameters cell and seed (Int32),
 * learning (Boolean), tables_in and tables_out (String).
 */
#define KIND_MAGIC 0x414c4333u /* "ALC3" */
#define AIRJET_SHELL "fmi3_shell.h"
#include "cell_kind.h"
