/*
 * Replay recorded observations through an exported controller: the check that the C gives
 * the commands of the Python controller, on any target (x86_64, aarch64 under qemu).
 *
 *   replay IN OUT
 *
 * IN: a little-endian file of records, each: a reset byte (1: start of an episode, the
 * controller's memory is reset before this record), 6 doubles (the observation, mm, rad,
 * mm/s, rad/s) and AIRJET_POLICY_N_DETECTORS bytes (the detector bits).  OUT: one signed
 * byte per nozzle and record.  Exit status 0, or 1 with a message on stderr.
 */
#include "airjet_controller.h"
#include "airjet_policy.h"

#include <stdio.h>
#include <string.h>

static double le_double(const unsigned char *b)
{
    unsigned long long u = 0;
    double d;
    int k;
    for (k = 7; k >= 0; --k) {
        u = (u << 8) | b[k];
    }
    memcpy(&d, &u, sizeof d);
    return d;
}

int main(int argc, char **argv)
{
    enum { D = AIRJET_POLICY_N_DETECTORS > 0 ? AIRJET_POLICY_N_DETECTORS : 1 };
    unsigned char rec[1 + 48 + D];
    size_t size = 1 + 48 + (size_t)AIRJET_POLICY_N_DETECTORS;
    int8_t valves[AIRJET_POLICY_N_NOZZLES];
    airjet_controller_state memory;
    FILE *in, *out;
    long n = 0;
    if (argc != 3) {
        fprintf(stderr, "usage: replay IN OUT\n");
        return 1;
    }
    in = fopen(argv[1], "rb");
    out = fopen(argv[2], "wb");
    if (in == NULL || out == NULL) {
        fprintf(stderr, "replay: cannot open %s or %s\n", argv[1], argv[2]);
        return 1;
    }
    airjet_controller_reset(&memory);
    while (fread(rec, 1, size, in) == size) {
        double obs[AIRJET_OBS_FIELDS];
        int k;
        if (rec[0]) {
            airjet_controller_reset(&memory);
        }
        for (k = 0; k < AIRJET_OBS_FIELDS; ++k) {
            obs[k] = le_double(&rec[1 + 8 * k]);
        }
        if (airjet_controller_step(&AIRJET_POLICY, &memory, obs, &rec[49], valves) != 0) {
            fprintf(stderr, "replay: record %ld refused\n", n);
            return 1;
        }
        fwrite(valves, 1, sizeof valves, out);
        ++n;
    }
    fclose(in);
    return fclose(out) == 0 ? 0 : 1;
}
