/* What the FMI 2.0 C harnesses share (fmi_harness.c, state_harness.c): a logger to stderr, the
 * loading of an FMI function from the library, and the value-reference file's groups. */
#ifndef AIRJET_FMI2_HARNESS_H
#define AIRJET_FMI2_HARNESS_H

#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env, (void)name, (void)category;
    fprintf(stderr, "[%d] %s\n", (int)status, message);
}

#define LOAD(name)                                                                             \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name);                                        \
    if (!name) { fprintf(stderr, "missing %s\n", #name); return 1; }

/* one line of the value-reference file: a count, then the references */
static fmi2ValueReference *read_group(FILE *f, int *count) {
    if (fscanf(f, "%d", count) != 1 || *count <= 0) return NULL;
    fmi2ValueReference *vr = malloc(*count * sizeof(*vr));
    for (int i = 0; vr && i < *count; i++)
        if (fscanf(f, "%u", &vr[i]) != 1) return NULL;
    return vr;
}

#endif
