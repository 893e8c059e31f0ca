/*
 * Entry points for the tests only (built into build/test/libairjet_<layout>.so,
 * never into an FMU): lets ctypes reach the model core without the FMI layer.
 */
#include <stdlib.h>

#include "model.h"

#define EXPORT __attribute__((visibility("default")))

EXPORT size_t airjet_test_sizeof(void) { return sizeof(ModelData); }

EXPORT ModelData *airjet_test_new(void) {
    ModelData *md = (ModelData *)calloc(1, sizeof(ModelData));
    if (md) airjet_set_defaults(md);
    return md;
}

EXPORT void airjet_test_free(ModelData *md) { free(md); }

/* Set a variable by value reference, after the same check the FMU makes. */
EXPORT int airjet_test_set(ModelData *md, unsigned vr, double value) {
    char msg[AIRJET_MSG_LEN];
    if (airjet_check_value(vr, value, msg, sizeof(msg))) return 1;
    double *r = airjet_real_ref(md, vr);
    if (r) *r = value;
    else *airjet_int_ref(md, vr) = (int)value;
    airjet_update_derived(md);
    return 0;
}

EXPORT double airjet_test_get(ModelData *md, unsigned vr) {
    double *r = airjet_real_ref(md, vr);
    if (r) return *r;
    int *k = airjet_int_ref(md, vr);
    return k ? (double)*k : 0.0 / 0.0;
}

EXPORT double *airjet_test_state(ModelData *md) { return md->s; }
EXPORT double airjet_test_time(const ModelData *md) { return md->time; }

EXPORT int airjet_test_n_nozzles(void) { return AIRJET_N_NOZZLES; }
EXPORT int airjet_test_n_detectors(void) { return AIRJET_N_DETECTORS; }
EXPORT void airjet_test_nozzle(int i, double *x, double *y, int *axis) {
    *x = AIRJET_NOZZLES[i].x;
    *y = AIRJET_NOZZLES[i].y;
    *axis = AIRJET_NOZZLES[i].axis;
}
EXPORT void airjet_test_detector(int j, double *x, double *y) {
    *x = AIRJET_DETECTORS[j].x;
    *y = AIRJET_DETECTORS[j].y;
}
EXPORT const char *airjet_test_variable_name(unsigned vr) {
    return vr < (unsigned)AIRJET_N_VARIABLES ? AIRJET_VARIABLES[vr].name : NULL;
}
EXPORT int airjet_test_n_variables(void) { return AIRJET_N_VARIABLES; }

/* Integrate from md's current state and time to t_end; 0 on success. */
EXPORT int airjet_test_advance(ModelData *md, double t_end) {
    char msg[AIRJET_MSG_LEN];
    return airjet_advance(md, t_end, msg, sizeof(msg));
}

EXPORT void airjet_test_stats(const ModelData *md, double *accepted, double *rejected, double *rhs) {
    *accepted = md->n_accepted;
    *rejected = md->n_rejected;
    *rhs = md->n_rhs;
}

EXPORT double airjet_test_events(const ModelData *md) { return md->n_events; }
