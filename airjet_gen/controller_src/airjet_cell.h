/*
 * AirJet exported controllers: the per-cell call of a fully decentralized controller.
 *
 * A cell of a smart surface carries one nozzle, its five detectors and its processing
 * unit.  Its whole controller is a const table of 32 commands, one per local observation
 * omega = b0 + 2 b1 + 4 b2 + 8 b3 + 16 b4, where b_k = 1 when the k-th detector of the
 * nozzle's view (ordered along the nozzle's +axis) is covered.  omega = 0 (no detector
 * covered) is the options framework's non-controlled observation: the valve stays closed.
 * Commands: -1 blows towards -axis, 0 closed, +1 blows towards +axis.  C99, freestanding.
 */
#ifndef AIRJET_CELL_H
#define AIRJET_CELL_H

#include <stdint.h>

/* The command of one cell for its detector bits (only the low 5 bits are read). */
int8_t airjet_cell_command(const int8_t table[32], uint8_t bits);

/* The local observation of a nozzle from the surface's detector readings (one byte per
 * detector, nonzero = covered) and its view (five detector indices, -1 where none). */
uint8_t airjet_cell_observation(const int16_t view[5], const uint8_t *detectors);

#endif
