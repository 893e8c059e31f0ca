/*
 * Counter-based random draws for the actuator failures and the nozzle gains.
 *
 * A draw is a pure function of its key (seed, stream, a, b): no generator
 * state to save, restore or share, so a run is reproducible whatever the
 * master's step size, the integrator's internal steps or the order of calls,
 * and two instances never influence each other.
 */
#include <math.h>

#include "model.h"

/* SplitMix64 finalizer (Steele, Lea and Flood, 2014): a bijective mixer of 64 bits. */
static unsigned long long mix64(unsigned long long z) {
    z += 0x9e3779b97f4a7c15ULL;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

double airjet_uniform(int seed, unsigned stream, long a, long b) {
    unsigned long long h = mix64((unsigned long long)(unsigned)seed ^ ((unsigned long long)stream << 32));
    h = mix64(h ^ (unsigned long long)a);
    h = mix64(h ^ (unsigned long long)b);
    return (double)(h >> 11) * (1.0 / 9007199254740992.0); /* 53 bits -> [0, 1) */
}

int airjet_failed(const ModelData *md, long cell, int i, int n) {
    /* stream 1: failures; b packs the nozzle and the face (N <= 64) */
    return airjet_uniform(md->seed, 1u, cell, (long)i * AIRJET_MAX_FACES + n) <
           md->failure_probability;
}

long airjet_cell_of(double t, double period) {
    double k = floor(t / period);
    /* an instant within round-off of the next cell's start belongs to it */
    if ((k + 1) * period - t <= 1e-9 * period) k += 1;
    if (!(k > -9e18 && k < 9e18)) return 0; /* no cell index for absurd times */
    return (long)k;
}
