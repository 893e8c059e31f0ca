/* The per-cell controller: see airjet_cell.h. */
#include "airjet_cell.h"

int8_t airjet_cell_command(const int8_t table[32], uint8_t bits)
{
    uint8_t omega = (uint8_t)(bits & 31u);
    if (omega == 0u) {
        return 0; /* non-controlled: closed, whatever the table holds */
    }
    return table[omega];
}

uint8_t airjet_cell_observation(const int16_t view[5], const uint8_t *detectors)
{
    uint8_t omega = 0u;
    int k;
    for (k = 0; k < 5; ++k) {
        if (view[k] >= 0 && detectors[view[k]] != 0u) {
            omega = (uint8_t)(omega | (1u << k));
        }
    }
    return omega;
}
