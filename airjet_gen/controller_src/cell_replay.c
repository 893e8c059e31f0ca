/* The replay harness of a learning cell (cell_replay.h). */
#include "cell_replay.h"

#include "airjet_learning_config.h"
#include "cell_record.h"
#include "learning_cell.h"

#if defined(__GNUC__)
#define AJ_NOINLINE __attribute__((noinline))
#else
#define AJ_NOINLINE
#endif

static AjLearningCell cell; /* static: the cell's RAM is its .bss */
/* the stack pointer (near enough: a local's address) where the period calls are made */
uintptr_t airjet_replay_stack;

AJ_NOINLINE void airjet_replay_begin(void) {
#if defined(__GNUC__)
    __asm__ volatile("" ::: "memory");
#endif
}

AJ_NOINLINE void airjet_replay_end(void) {
#if defined(__GNUC__)
    __asm__ volatile("" ::: "memory");
#endif
}

void airjet_put_uint(uint32_t v) {
    char text[11];
    int i = 10;
    text[i] = 0;
    do {
        text[--i] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v && i > 0);
    airjet_put(text + i);
}

/* the bits of a double (no memcpy: freestanding) */
static uint64_t bits_of(double v) {
    union {
        double d;
        uint64_t u;
    } x;
    x.d = v;
    return x.u;
}

static uint32_t equal_doubles(const double *a, const double *b, uint32_t n) {
    uint32_t i, same = 0;
    for (i = 0; i < n; i++) same += bits_of(a[i]) == bits_of(b[i]);
    return same;
}

int airjet_cell_replay(void) {
    uint32_t k, commands = 0, values = 0, j;
    const uint32_t n_values = 4u * AJ_CELL_PAIRS + AJ_CELL_PAIRS + AJ_CELL_STATES;
    if (airjet_learning_setup(&cell, AIRJET_RECORD_CELL, 1, airjet_record_key_words, AIRJET_RECORD_N_KEY_WORDS) !=
        0) {
        airjet_put("airjet cell replay: the cell's settings were refused\n");
        return 2;
    }
    airjet_replay_stack = (uintptr_t)&k;
    airjet_replay_begin();
    for (k = 0; k < AIRJET_RECORD_N; k++)
        commands += aj_learning_cell_period(&cell, airjet_record_bits[k], airjet_record_reward[k],
                                            airjet_record_flags[k]) == airjet_record_command[k];
    airjet_replay_end();
    values += equal_doubles(cell.Q, airjet_record_Q, AJ_CELL_PAIRS);
    values += equal_doubles(cell.Qmax, airjet_record_Qmax, AJ_CELL_PAIRS);
    values += equal_doubles(cell.F, airjet_record_F, AJ_CELL_PAIRS);
    values += equal_doubles(cell.E, airjet_record_E, AJ_CELL_PAIRS);
    for (j = 0; j < AJ_CELL_PAIRS; j++) values += cell.visited[j] == airjet_record_visited[j];
    for (j = 0; j < AJ_CELL_STATES; j++) values += cell.greedy[j] == airjet_record_greedy[j];
    airjet_put("airjet cell replay: cell ");
    airjet_put_uint(AIRJET_RECORD_CELL);
    airjet_put(", ");
    airjet_put_uint(AIRJET_RECORD_N);
    airjet_put(" period calls\ncommands equal: ");
    airjet_put_uint(commands);
    airjet_put(" of ");
    airjet_put_uint(AIRJET_RECORD_N);
    airjet_put("\ntable values equal (bit for bit): ");
    airjet_put_uint(values);
    airjet_put(" of ");
    airjet_put_uint(n_values);
    airjet_put("\ncell state: ");
    airjet_put_uint((uint32_t)sizeof(AjLearningCell));
    airjet_put(" bytes\n");
    airjet_put(commands == AIRJET_RECORD_N && values == n_values ? "result: PASS\n" : "result: FAIL\n");
    return commands == AIRJET_RECORD_N && values == n_values ? 0 : 1;
}
