/*
 * Benchmark harness: drives an AirJet FMU's binary through its FMI 2.0 functions
 * from C, no importer in between.
 *
 *   fmi_harness LIBRARY GUID VR_FILE PATTERNS_FILE N_STEPS EPISODE_STEPS X0 Y0
 *
 * VR_FILE lists value references, resolved by name from modelDescription.xml by
 * bench_fmu.py, one group per line, each a count then the references:
 * x0 and y0; the valves; the real outputs; the sensors.
 * PATTERNS_FILE holds int32 valve commands, one per valve per pattern; step k uses
 * pattern k mod n_patterns.  Every EPISODE_STEPS steps the state saved after
 * initialization is restored (the object goes back over the surface).
 * Prints the wall time per step in seconds and the final x, y.
 */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fmi2_harness.h"



int main(int argc, char **argv) {
    if (argc != 9) {
        fprintf(stderr, "usage: %s LIBRARY GUID VR_FILE PATTERNS N_STEPS EPISODE_STEPS X0 Y0\n", argv[0]);
        return 2;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 1; }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2SetInteger) LOAD(fmi2SetReal) LOAD(fmi2GetReal)
    LOAD(fmi2GetBoolean) LOAD(fmi2DoStep) LOAD(fmi2GetFMUstate) LOAD(fmi2SetFMUstate)
    LOAD(fmi2FreeFMUstate) LOAD(fmi2FreeInstance)
    fmi2ValueReference *groups[4];
    int counts[4];
    if (read_groups(argv[3], groups, counts)) return 1;
    fmi2ValueReference *vr_start = groups[0], *vr_valve = groups[1], *vr_out = groups[2], *vr_sensor = groups[3];
    const int n = counts[1], n_out = counts[2], n_det = counts[3];
    const long n_steps = atol(argv[5]), episode = atol(argv[6]);
    long n_patterns;
    int *patterns = read_patterns(argv[4], n, &n_patterns);
    if (!patterns) return 1;
    fmi2Real *out = malloc(n_out * sizeof(*out));
    fmi2Boolean *sensors = malloc(n_det * sizeof(*sensors));

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("bench", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
    if (!c) return 1;
    fmi2SetupExperiment(c, fmi2False, 0, 0, fmi2False, 0);
    fmi2EnterInitializationMode(c);
    fmi2Real start[2] = {atof(argv[7]), atof(argv[8])};
    if (fmi2SetReal(c, vr_start, 2, start) > fmi2Warning) return 1;
    if (fmi2ExitInitializationMode(c) > fmi2Warning) return 1;
    fmi2FMUstate saved = NULL;
    fmi2GetFMUstate(c, &saved);

    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    long j = 0; /* periods since the last restore: t = j T, as the Python master counts them */
    for (long k = 0; k < n_steps; k++) {
        if (k > 0 && k % episode == 0) {
            fmi2SetFMUstate(c, saved);
            j = 0;
        }
        if (fmi2SetInteger(c, vr_valve, n, patterns + (k % n_patterns) * n) > fmi2Warning) return 1;
        if (fmi2DoStep(c, j * AIRJET_SAMPLE_PERIOD, (j + 1) * AIRJET_SAMPLE_PERIOD - j * AIRJET_SAMPLE_PERIOD, fmi2True) > fmi2Warning) return 1;
        j++;
        fmi2GetReal(c, vr_out, n_out, out);
        fmi2GetBoolean(c, vr_sensor, n_det, sensors);
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    double dt = (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec);
    printf("%.9e %.17g %.17g\n", dt / n_steps, out[0], out[1]);
    fmi2FreeFMUstate(c, &saved);
    fmi2FreeInstance(c);
    return 0;
}
