/*
 * For valgrind memcheck: a run of N_STEPS steps with state save/restore/serialize, then
 * N_CYCLES instantiate/initialize/step/free cycles.
 *
 *   memcheck_harness LIBRARY GUID VR_VALVE1 VR_X N_STEPS N_CYCLES
 */
#include "fmi2Functions.h"
#include "harness.h"


static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...) {
    (void)e, (void)n, (void)s, (void)c, (void)m;
}


int main(int argc, char **argv) {
    if (argc != 7) return 2;
    void *lib = dlopen(argv[1], RTLD_NOW);
    if (!lib) return 1;
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode) LOAD(fmi2ExitInitializationMode)
    LOAD(fmi2SetInteger) LOAD(fmi2GetReal) LOAD(fmi2DoStep) LOAD(fmi2FreeInstance) LOAD(fmi2GetFMUstate)
    LOAD(fmi2SetFMUstate) LOAD(fmi2FreeFMUstate) LOAD(fmi2SerializedFMUstateSize) LOAD(fmi2SerializeFMUstate)
    LOAD(fmi2DeSerializeFMUstate)
    fmi2ValueReference vr_valve1 = (fmi2ValueReference)atoi(argv[3]), vr_x = (fmi2ValueReference)atoi(argv[4]);
    int n_steps = atoi(argv[5]), n_cycles = atoi(argv[6]);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2ValueReference vr[96];
    fmi2Integer v[96];
    for (int i = 0; i < 96; i++) vr[i] = vr_valve1 + (fmi2ValueReference)i;
    for (int cycle = 0; cycle <= n_cycles; cycle++) {
        fmi2Component c = fmi2Instantiate("m", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
        if (!c) return 1;
        fmi2SetupExperiment(c, fmi2False, 0, 0, fmi2False, 0);
        fmi2EnterInitializationMode(c);
        fmi2ExitInitializationMode(c);
        int steps = cycle == 0 ? n_steps : 3;
        fmi2FMUstate s = NULL;
        for (int k = 0; k < steps; k++) {
            for (int i = 0; i < 96; i++) v[i] = ((i * 5 + k) % 3) - 1;
            fmi2SetInteger(c, vr, 96, v);
            if (fmi2DoStep(c, k * AIRJET_SAMPLE_PERIOD, (k + 1) * AIRJET_SAMPLE_PERIOD - k * AIRJET_SAMPLE_PERIOD, fmi2True) > fmi2Warning) return 1;
            fmi2Real x;
            fmi2GetReal(c, &vr_x, 1, &x);
            if (k == steps / 2) fmi2GetFMUstate(c, &s);
        }
        if (s) {
            size_t size;
            fmi2SerializedFMUstateSize(c, s, &size);
            fmi2Byte *buf = malloc(size);
            fmi2SerializeFMUstate(c, s, buf, size);
            fmi2FMUstate s2 = NULL;
            fmi2DeSerializeFMUstate(c, buf, size, &s2);
            fmi2SetFMUstate(c, s2);
            fmi2FreeFMUstate(c, &s2);
            free(buf);
            fmi2FreeFMUstate(c, &s);
        }
        fmi2FreeInstance(c);
    }
    dlclose(lib);
    return 0;
}
