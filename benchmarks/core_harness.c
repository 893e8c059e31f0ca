/*
 * The limit: the model core's own step, no FMI layer (compiled with the model sources).
 *
 *   core_harness PATTERNS N_STEPS EPISODE_STEPS X0 Y0
 *
 * Same loop as fmi_harness.c: valve pattern k mod n_patterns, one sample period (AIRJET_SAMPLE_PERIOD) per step, the state
 * saved after initialization restored every EPISODE_STEPS steps, outputs (sensors, thrust)
 * computed each step as the FMU does when they are read.  Prints seconds per step and the
 * final x, y.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "model.h" /* AIRJET_SAMPLE_PERIOD: the generated config.h */
#include "harness.h"

static unsigned vr_of(const char *name) {
    for (unsigned vr = 0; vr < (unsigned)AIRJET_N_VARIABLES; vr++)
        if (strcmp(AIRJET_VARIABLES[vr].name, name) == 0) return vr;
    fprintf(stderr, "no variable %s\n", name);
    exit(1);
}

int main(int argc, char **argv) {
    if (argc != 6) {
        fprintf(stderr, "usage: %s PATTERNS N_STEPS EPISODE_STEPS X0 Y0\n", argv[0]);
        return 2;
    }
    long n_patterns;
    int *patterns = read_patterns(argv[1], AIRJET_N_NOZZLES, &n_patterns);
    if (!patterns) return 1;
    const long n_steps = atol(argv[2]), episode = atol(argv[3]);
    static ModelData md, saved;
    char msg[AIRJET_MSG_LEN];
    airjet_set_defaults(&md);
    *airjet_real_ref(&md, vr_of("x0")) = atof(argv[4]);
    *airjet_real_ref(&md, vr_of("y0")) = atof(argv[5]);
    if (airjet_initialize(&md, 0.0, msg, sizeof(msg))) return 1;
    saved = md;
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    long j = 0; /* periods since the last restore: t = j T */
    for (long k = 0; k < n_steps; k++) {
        if (k > 0 && k % episode == 0) {
            md = saved;
            j = 0;
        }
        memcpy(md.valve, patterns + (k % n_patterns) * AIRJET_N_NOZZLES, sizeof(md.valve));
        if (airjet_advance(&md, j * AIRJET_SAMPLE_PERIOD + ((j + 1) * AIRJET_SAMPLE_PERIOD - j * AIRJET_SAMPLE_PERIOD), msg,
                           sizeof(msg))) return 1;
        j++;
        airjet_update_outputs(&md);
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    double dt = (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec);
    printf("%.9e %.17g %.17g\n", dt / n_steps, md.s[0], md.s[1]);
    free(patterns);
    return 0;
}
