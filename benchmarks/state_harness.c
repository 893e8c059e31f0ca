/*
 * Moves a serialized FMU state between machines: the portability check of AirJet's
 * serialized states (tests/test_release.py runs it on x86_64 and, under qemu, on aarch64).
 *
 *   state_harness LIBRARY GUID VR_FILE save STATE_FILE N_STEPS   # init, N steps, serialize, N more steps
 *   state_harness LIBRARY GUID VR_FILE load STATE_FILE N_STEPS   # init, deserialize and restore, N steps
 *   state_harness LIBRARY GUID VR_FILE soak - N_STEPS            # the soak (benchmarks/soak.py)
 *
 * soak: N_STEPS periods; every 50 a state is saved, serialized, deserialized, restored and
 * both freed; every 100,000 the instance is freed and a new one made.  Prints, after every
 * 100,000 periods, the periods done and the resident memory (kB, /proc/self/statm).
 *
 * VR_FILE: as fmi_harness.c's (x0 and y0; the valves; the real outputs; the sensors).  The
 * object starts at (7.5, 7.5) mm; step k (k = 0, 1, ...) applies a valve pattern drawn from k
 * alone, so a run restored at step N continues with the patterns of the run that saved it.
 * Prints the real outputs after the last step (%.17g).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_harness.h"


#define CHECK(call)                                                                            \
    if ((call) != fmi2OK) { fprintf(stderr, "%s failed\n", #call); return 1; }


/* valve i of step k in {-1, 0, 1}: a hash of (k, i), the same on every machine */
static fmi2Integer pattern(unsigned k, unsigned i) {
    unsigned long long x = (unsigned long long)k * 0x9E3779B97F4A7C15ULL + i * 0xBF58476D1CE4E5B9ULL + 1;
    x ^= x >> 31;
    x *= 0x94D049BB133111EBULL;
    x ^= x >> 29;
    return (fmi2Integer)(x % 3) - 1;
}

static long resident_kb(void) {
    long pages = 0, resident = 0;
    FILE *f = fopen("/proc/self/statm", "r");
    if (!f) return -1;
    if (fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = -1;
    fclose(f);
    return resident * 4; /* 4 kB pages */
}

static int soak(void *lib, const char *guid, fmi2ValueReference *vr_start, fmi2ValueReference *vr_valve, int n,
                long n_steps);

int main(int argc, char **argv) {
    if (argc != 7 || (strcmp(argv[4], "save") != 0 && strcmp(argv[4], "load") != 0 && strcmp(argv[4], "soak") != 0)) {
        fprintf(stderr, "usage: %s LIBRARY GUID VR_FILE save|load|soak STATE_FILE N_STEPS\n", argv[0]);
        return 2;
    }
    const int saving = strcmp(argv[4], "save") == 0;
    const int n_steps = atoi(argv[6]);
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 1; }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2SetInteger) LOAD(fmi2SetReal) LOAD(fmi2GetReal)
    LOAD(fmi2DoStep) LOAD(fmi2GetFMUstate) LOAD(fmi2SetFMUstate) LOAD(fmi2FreeFMUstate) LOAD(fmi2FreeInstance)
    LOAD(fmi2SerializedFMUstateSize) LOAD(fmi2SerializeFMUstate) LOAD(fmi2DeSerializeFMUstate)
    fmi2ValueReference *groups[4];
    int counts[4];
    if (read_groups(argv[3], groups, counts)) return 1;
    fmi2ValueReference *vr_start = groups[0], *vr_valve = groups[1], *vr_out = groups[2];
    const int n = counts[1], n_out = counts[2];
    if (strcmp(argv[4], "soak") == 0) return soak(lib, argv[2], vr_start, vr_valve, n, atol(argv[6]));
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("state", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
    if (!c) return 1;
    const fmi2Real start[2] = {0.0075, 0.0075};
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
    CHECK(fmi2SetReal(c, vr_start, 2, start))
    CHECK(fmi2EnterInitializationMode(c))
    CHECK(fmi2ExitInitializationMode(c))
    fmi2Integer *valves = malloc(n * sizeof(*valves));
    unsigned k = 0;
    if (!saving) { /* restore the state the other machine serialized, at step n_steps */
        FILE *fs = fopen(argv[5], "rb");
        if (!fs) { perror(argv[5]); return 1; }
        static fmi2Byte buffer[1 << 20];
        size_t size = fread(buffer, 1, sizeof(buffer), fs);
        fclose(fs);
        fmi2FMUstate s = NULL;
        CHECK(fmi2DeSerializeFMUstate(c, buffer, size, &s))
        CHECK(fmi2SetFMUstate(c, s))
        CHECK(fmi2FreeFMUstate(c, &s))
        k = (unsigned)n_steps;
    }
    for (int round = 0; round < (saving ? 2 : 1); round++) {
        for (int j = 0; j < n_steps; j++, k++) {
            for (int i = 0; i < n; i++) valves[i] = pattern(k, (unsigned)i);
            CHECK(fmi2SetInteger(c, vr_valve, (size_t)n, valves))
            CHECK(fmi2DoStep(c, k * AIRJET_SAMPLE_PERIOD, AIRJET_SAMPLE_PERIOD, fmi2True))
        }
        if (saving && round == 0) {
            fmi2FMUstate s = NULL;
            size_t size = 0;
            CHECK(fmi2GetFMUstate(c, &s))
            CHECK(fmi2SerializedFMUstateSize(c, s, &size))
            fmi2Byte *bytes = malloc(size);
            CHECK(fmi2SerializeFMUstate(c, s, bytes, size))
            FILE *fs = fopen(argv[5], "wb");
            if (!fs || fwrite(bytes, 1, size, fs) != size || fclose(fs) != 0) { perror(argv[5]); return 1; }
            CHECK(fmi2FreeFMUstate(c, &s))
            free(bytes);
        }
    }
    fmi2Real *out = malloc(n_out * sizeof(*out));
    CHECK(fmi2GetReal(c, vr_out, (size_t)n_out, out))
    for (int i = 0; i < n_out; i++) printf("%.17g\n", out[i]);
    fmi2FreeInstance(c);
    return 0;
}

static int soak(void *lib, const char *guid, fmi2ValueReference *vr_start, fmi2ValueReference *vr_valve, int n,
                long n_steps) {
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2SetInteger) LOAD(fmi2SetReal) LOAD(fmi2DoStep) LOAD(fmi2GetFMUstate)
    LOAD(fmi2SetFMUstate) LOAD(fmi2FreeFMUstate) LOAD(fmi2FreeInstance) LOAD(fmi2SerializedFMUstateSize)
    LOAD(fmi2SerializeFMUstate) LOAD(fmi2DeSerializeFMUstate) LOAD(fmi2Reset)
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    const fmi2Real start[2] = {0.0075, 0.0075};
    fmi2Integer *valves = malloc(n * sizeof(*valves));
    fmi2Component c = NULL;
    unsigned k = 0; /* periods of the current instance since its start */
    static fmi2Byte bytes[1 << 16];
    for (long done = 0; done < n_steps; done++, k++) {
        if (done % 100000 == 0) {
            if (c) fmi2FreeInstance(c);
            c = fmi2Instantiate("soak", fmi2CoSimulation, guid, "", &cb, fmi2False, fmi2False);
            if (!c) return 1;
            k = 0;
        }
        if (k % 1000 == 0) { /* a new episode: back to the start */
            CHECK(fmi2Reset(c))
            CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
            CHECK(fmi2SetReal(c, vr_start, 2, start))
            CHECK(fmi2EnterInitializationMode(c))
            CHECK(fmi2ExitInitializationMode(c))
            k = 0;
        }
        for (int i = 0; i < n; i++) valves[i] = pattern(k, (unsigned)i);
        CHECK(fmi2SetInteger(c, vr_valve, (size_t)n, valves))
        CHECK(fmi2DoStep(c, k * AIRJET_SAMPLE_PERIOD, AIRJET_SAMPLE_PERIOD, fmi2False))
        if (k % 50 == 49) {
            fmi2FMUstate s = NULL, t = NULL;
            size_t size = 0;
            CHECK(fmi2GetFMUstate(c, &s))
            CHECK(fmi2SerializedFMUstateSize(c, s, &size))
            if (size > sizeof(bytes)) return 1;
            CHECK(fmi2SerializeFMUstate(c, s, bytes, size))
            CHECK(fmi2DeSerializeFMUstate(c, bytes, size, &t))
            CHECK(fmi2SetFMUstate(c, t))
            CHECK(fmi2FreeFMUstate(c, &s))
            CHECK(fmi2FreeFMUstate(c, &t))
        }
        if ((done + 1) % 100000 == 0) {
            printf("%ld %ld\n", done + 1, resident_kb());
            fflush(stdout);
        }
    }
    fmi2FreeInstance(c);
    free(valves);
    return 0;
}
