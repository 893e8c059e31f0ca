/* The registry of live handles: see registry.h. */
#include "registry.h"

#include <stddef.h>
#include <stdint.h>

#define SLOTS (2 * AJ_REGISTRY_CAPACITY) /* at most half full: short probes */
#define TOMBSTONE ((void *)(uintptr_t)1)  /* a removed entry: probes go on past it */

#if defined(__GNUC__)
#define LOAD(p) __atomic_load_n((p), __ATOMIC_ACQUIRE)
#define STORE(p, v) __atomic_store_n((p), (v), __ATOMIC_RELEASE)
#define CAS(p, expected, v) __atomic_compare_exchange_n((p), (expected), (v), 0, __ATOMIC_ACQ_REL, __ATOMIC_ACQUIRE)
#define ADD(p, v) __atomic_add_fetch((p), (v), __ATOMIC_ACQ_REL)
#else /* another compiler: the same tables, correct for one thread at a time */
#define LOAD(p) (*(p))
#define STORE(p, v) (*(p) = (v))
static int cas_plain(void **p, void **expected, void *v) {
    if (*p != *expected) { *expected = *p; return 0; }
    *p = v;
    return 1;
}
#define CAS(p, expected, v) cas_plain((p), (expected), (v))
#define ADD(p, v) (*(p) += (v))
#endif

static void *table[2][SLOTS];
static int live[2];

static size_t home(const void *handle) {
    uint64_t x = (uint64_t)(uintptr_t)handle;
    x ^= x >> 33;
    x *= 0xff51afd7ed558ccdULL; /* a 64-bit mixer (MurmurHash3's finalizer) */
    x ^= x >> 33;
    return (size_t)(x % SLOTS);
}

int aj_registry_add(AjRegistryKind kind, const void *handle) {
    if (handle == NULL || handle == TOMBSTONE) return -1;
    if (ADD(&live[kind], 1) > AJ_REGISTRY_CAPACITY) {
        ADD(&live[kind], -1);
        return -1;
    }
    void **t = table[kind];
    for (size_t i = home(handle), n = 0; n < SLOTS; i = (i + 1) % SLOTS, n++) {
        void *cur = LOAD(&t[i]);
        while (cur == NULL || cur == TOMBSTONE) {
            if (CAS(&t[i], &cur, (void *)handle)) return 0;
        }
    }
    ADD(&live[kind], -1); /* not reached while live <= capacity < SLOTS */
    return -1;
}

int aj_registry_has(AjRegistryKind kind, const void *handle) {
    if (handle == NULL || handle == TOMBSTONE) return 0;
    void **t = table[kind];
    for (size_t i = home(handle), n = 0; n < SLOTS; i = (i + 1) % SLOTS, n++) {
        void *cur = LOAD(&t[i]);
        if (cur == handle) return 1;
        if (cur == NULL) return 0;
    }
    return 0;
}

void aj_registry_remove(AjRegistryKind kind, const void *handle) {
    if (handle == NULL || handle == TOMBSTONE) return;
    void **t = table[kind];
    for (size_t i = home(handle), n = 0; n < SLOTS; i = (i + 1) % SLOTS, n++) {
        void *cur = LOAD(&t[i]);
        if (cur == handle) {
            STORE(&t[i], TOMBSTONE);
            ADD(&live[kind], -1);
            return;
        }
        if (cur == NULL) return;
    }
}

void aj_registry_each(AjRegistryKind kind, void (*f)(void *handle, void *arg), void *arg) {
    void **t = table[kind];
    for (size_t i = 0; i < SLOTS; i++) {
        void *cur = LOAD(&t[i]);
        if (cur != NULL && cur != TOMBSTONE) f(cur, arg);
    }
}
