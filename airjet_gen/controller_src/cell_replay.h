/*
 * The replay harness of a learning cell (AirJet `export --as c --learning`): one cell's recorded
 * period calls go in (cell_record.h: its detector bits, the broadcast reward and the episode
 * flags of a learning run of AirJet), and the harness checks the cell's commands and, at the
 * end, every value of its tables against those the Python reference computed, bit for bit.
 * It runs on the workstation (cell_host.c) and on a bare-metal Cortex-M (cortex_m_start.c).
 */
#ifndef AIRJET_CELL_REPLAY_H
#define AIRJET_CELL_REPLAY_H

#include <stdint.h>

/* Write a string where the platform prints (stdout, or the debugger's console by semihosting). */
void airjet_put(const char *s);

/* Write an unsigned number in decimal. */
void airjet_put_uint(uint32_t v);

/* Replay the record: prints the counts of equal commands and table values; 0 when all are equal. */
int airjet_cell_replay(void);

/* Called just before the first and just after the last period call (an instruction counter
 * outside the program, such as qemu's execution trace, counts what lies between them). */
void airjet_replay_begin(void);
void airjet_replay_end(void);

/* The address of the replay loop's stack frame (a bare-metal platform measures the stack the
 * period calls use below it). */
extern uintptr_t airjet_replay_stack;

#endif
