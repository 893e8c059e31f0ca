/*
 * One learning cell as an FMI 2.0 co-simulation FMU (AirJetLearningCell): the smart surface's
 * decentralized loop with one FMU per cell (airjet export --as ssp --learning --per-cell).
 *
 * Inputs: the cell's five detector bits bit[1..5] (its view, ordered along its nozzle's +axis; a
 * bit with no detector stays unconnected, false), and from the reward FMU (fmi2_reward.c) the
 * broadcast `call`, `flags` and `reward` of the period call due.  Output: its valve command.
 * Parameters: `cell` (its index on the surface: its share of each period's variates), `seed`,
 * `learning`, and the tables files `tables_in` / `tables_out` (one cell's state).
 *
 * Timing in a Jacobi master: the reward FMU's outputs at t_k come from its sample at t_(k-1), one
 * period behind the detectors.  So at each step the cell makes the call due with the bits it
 * received at the step before (the sample the reward belongs to), then keeps the bits it gets now:
 * a command acts two periods after its sample (AirJet's command_delay = 2), and the cells learn
 * exactly what AirJet's loop learns under that delay.
 */
#define KIND_MAGIC 0x414c434cu /* "ALCL" */
#define AIRJET_SHELL "fmi2_shell.h"
#include "cell_kind.h"
