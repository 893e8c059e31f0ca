/*
 * The replay harness on a bare-metal Cortex-M (any of them: ARMv6-M and up), for qemu-system-arm
 * (-M microbit: Cortex-M0; -M mps2-an385: M3; -M mps2-an386: M4) or a board with a debugger:
 * the vector table, the start-up code, the console by semihosting (`bkpt 0xab`; qemu:
 * -semihosting-config enable=on,target=native), and the stack's high-water mark.
 * Link with cortex_m.ld and -nostdlib -lgcc (libgcc: the double-precision soft float).
 */
#include <stddef.h>
#include <stdint.h>

#include "cell_replay.h"

extern uint32_t __stack_top, __data_start, __data_end, __data_load, __bss_start, __bss_end;

#define SYS_WRITE0 0x04u
#define SYS_EXIT 0x18u
#define ADP_STOPPED_APPLICATION_EXIT 0x20026u
#define ADP_STOPPED_RUN_TIME_ERROR 0x20023u
#define STACK_PAINT 0xA5A5A5A5u

static void semihost(uint32_t op, const void *arg) {
    register uint32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
}

void airjet_put(const char *s) { semihost(SYS_WRITE0, s); }

/* what the compiler may call for struct copies (no libc here) */
void *memcpy(void *dst, const void *src, size_t n) {
    uint8_t *d = dst;
    const uint8_t *s = src;
    while (n--) *d++ = *s++;
    return dst;
}

void *memset(void *dst, int c, size_t n) {
    uint8_t *d = dst;
    while (n--) *d++ = (uint8_t)c;
    return dst;
}

void reset_handler(void) {
    uint32_t *p = &__data_start, *l = &__data_load, *sp;
    uint32_t unused = 0;
    int status;
    while (p < &__data_end) *p++ = *l++;
    for (p = &__bss_start; p < &__bss_end;) *p++ = 0;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    for (p = &__bss_end; p < sp - 16;) *p++ = STACK_PAINT; /* below this frame: painted */
    status = airjet_cell_replay();
    for (p = &__bss_end; p < sp && *p == STACK_PAINT; p++) unused += 4u;
    /* the deepest word written: p; the period calls' stack lies between it and the replay's frame */
    airjet_put("stack used: ");
    airjet_put_uint((uint32_t)((uint8_t *)&__stack_top - (uint8_t *)&__bss_end) - unused);
    airjet_put(" bytes, by a period call: ");
    airjet_put_uint((uint32_t)(airjet_replay_stack - (uintptr_t)p));
    airjet_put(" bytes\n");
    semihost(SYS_EXIT, (const void *)(uintptr_t)(status == 0 ? ADP_STOPPED_APPLICATION_EXIT : ADP_STOPPED_RUN_TIME_ERROR));
    for (;;) {
    }
}

static void fault(void) {
    airjet_put("airjet cell replay: fault\n");
    semihost(SYS_EXIT, (const void *)(uintptr_t)ADP_STOPPED_RUN_TIME_ERROR);
    for (;;) {
    }
}

/* initial stack pointer, reset, NMI, HardFault */
__attribute__((section(".vectors"), used)) static const void *const vectors[4] = {
    &__stack_top, (const void *)reset_handler, (const void *)fault, (const void *)fault};
