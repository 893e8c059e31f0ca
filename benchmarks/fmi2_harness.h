/* What the FMI 2.0 C harnesses share (fmi_harness.c, state_harness.c) beyond harness.h: a logger to stderr and
 * the value-reference file's groups. */
#ifndef AIRJET_FMI2_HARNESS_H
#define AIRJET_FMI2_HARNESS_H

#include "fmi2Functions.h"
#include "harness.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env, (void)name, (void)category;
    fprintf(stderr, "[%d] %s\n", (int)status, message);
}

/* one line of the value-reference file: a count, then the references */
static fmi2ValueReference *read_group(FILE *f, int *count) {
    if (fscanf(f, "%d", count) != 1 || *count <= 0) return NULL;
    fmi2ValueReference *vr = malloc(*count * sizeof(*vr));
    for (int i = 0; vr && i < *count; i++)
        if (fscanf(f, "%u", &vr[i]) != 1) return NULL;
    return vr;
}

/* The value-reference file `path`: the start (x0, y0), the valves, the outputs and the sensors (groups[0..3], their
 * counts in n[0..3]); 0, or 1 with a message. */
static int read_groups(const char *path, fmi2ValueReference *groups[4], int n[4]) {
    FILE *fv = fopen(path, "r");
    if (!fv) { perror(path); return 1; }
    for (int g = 0; g < 4; g++) groups[g] = read_group(fv, &n[g]);
    fclose(fv);
    if (!groups[0] || !groups[1] || !groups[2] || !groups[3] || n[0] != 2) {
        fprintf(stderr, "%s: malformed value-reference file\n", path);
        return 1;
    }
    return 0;
}

#endif
