/*
 * Minimal FMI 3.0 harness (portability check): drives an AirJet FMI 3.0 binary from C.
 *
 *   fmi3_harness LIBRARY TOKEN VR_X0 VR_Y0 VR_VALVE VR_X VR_Y N_VALVES N_STEPS X0 Y0
 *
 * Step k sets valve i to ((i * 7 + k * 3) % 3) - 1, advances one sample period (AIRJET_SAMPLE_PERIOD); prints the final x, y.
 */
#include "fmi3Functions.h"
#include "harness.h"


static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env;
    fprintf(stderr, "[%d] %s: %s\n", (int)status, category, message);
}


int main(int argc, char **argv) {
    if (argc != 12) {
        fprintf(stderr, "usage: %s LIB TOKEN VR_X0 VR_Y0 VR_VALVE VR_X VR_Y N_VALVES N_STEPS X0 Y0\n", argv[0]);
        return 2;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 1; }
    LOAD(fmi3InstantiateCoSimulation) LOAD(fmi3EnterInitializationMode) LOAD(fmi3ExitInitializationMode)
    LOAD(fmi3SetFloat64) LOAD(fmi3SetInt8) LOAD(fmi3GetFloat64) LOAD(fmi3DoStep) LOAD(fmi3FreeInstance)
    fmi3ValueReference vr_start[2] = {(fmi3ValueReference)atoi(argv[3]), (fmi3ValueReference)atoi(argv[4])};
    fmi3ValueReference vr_valve = (fmi3ValueReference)atoi(argv[5]);
    fmi3ValueReference vr_out[2] = {(fmi3ValueReference)atoi(argv[6]), (fmi3ValueReference)atoi(argv[7])};
    const int n = atoi(argv[8]), steps = atoi(argv[9]);
    fmi3Instance c = fmi3InstantiateCoSimulation("harness", argv[2], "", fmi3False, fmi3False, fmi3False, fmi3False,
                                                 NULL, 0, NULL, logger, NULL);
    if (!c) return 1;
    fmi3Float64 start[2] = {atof(argv[10]), atof(argv[11])};
    if (fmi3EnterInitializationMode(c, fmi3False, 0, 0, fmi3False, 0) != fmi3OK) return 1;
    if (fmi3SetFloat64(c, vr_start, 2, start, 2) != fmi3OK) return 1;
    if (fmi3ExitInitializationMode(c) != fmi3OK) return 1;
    fmi3Int8 *valves = malloc(n);
    fmi3Float64 out[2] = {0, 0};
    for (int k = 0; k < steps; k++) {
        for (int i = 0; i < n; i++) valves[i] = (fmi3Int8)(((i * 7 + k * 3) % 3) - 1);
        if (fmi3SetInt8(c, &vr_valve, 1, valves, (size_t)n) != fmi3OK) return 1;
        fmi3Boolean ev, term, early;
        fmi3Float64 last;
        if (fmi3DoStep(c, k * AIRJET_SAMPLE_PERIOD, (k + 1) * AIRJET_SAMPLE_PERIOD - k * AIRJET_SAMPLE_PERIOD, fmi3True, &ev, &term, &early, &last) != fmi3OK) return 1;
        if (fmi3GetFloat64(c, vr_out, 2, out, 2) != fmi3OK) return 1;
    }
    printf("%.17g %.17g\n", out[0], out[1]);
    fmi3FreeInstance(c);
    free(valves);
    return 0;
}
