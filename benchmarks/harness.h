/* What every C harness of benchmarks/ shares (fmi_harness.c, state_harness.c, fmi3_harness.c, core_harness.c,
 * memcheck_harness.c): the sample period as the compiler was given it, the loading of an FMI function from the
 * library, and the valve-pattern file. */
#ifndef AIRJET_HARNESS_H
#define AIRJET_HARNESS_H

#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>

#ifndef AIRJET_SAMPLE_PERIOD
#error "compile with -DAIRJET_SAMPLE_PERIOD=<the plant FMU's stepSize> (benchmarks/harnesses.py does)"
#endif

#define LOAD(name)                                                                             \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name);                                        \
    if (!name) { fprintf(stderr, "missing %s\n", #name); return 1; }

/* The valve patterns of `path` (binary ints, `width` a pattern), their count in *count; NULL when unreadable. */
static inline int *read_patterns(const char *path, long width, long *count) {
    FILE *f = fopen(path, "rb");
    long bytes;
    int *patterns;
    if (!f) { perror(path); return NULL; }
    fseek(f, 0, SEEK_END);
    bytes = ftell(f);
    fseek(f, 0, SEEK_SET);
    *count = bytes / (long)(width * sizeof(int));
    patterns = malloc(bytes);
    if (!patterns || *count < 1 || fread(patterns, 1, bytes, f) != (size_t)bytes) {
        fclose(f);
        free(patterns);
        return NULL;
    }
    fclose(f);
    return patterns;
}

#endif
