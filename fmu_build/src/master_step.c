/*
 * One period of the co-simulation master in one foreign call: set all valves, do the step,
 * read all real outputs, through the FMU's own FMI 2.0 functions (passed as pointers).
 * Built as build/libairjet_step.so for co_sim.Plant; it saves the Python-to-C crossings of
 * three separate calls, not any FMI call.  Not part of any FMU.
 */
#include <stddef.h>

#include "master_step.h"

__attribute__((visibility("default"))) int airjet_master_step(
    fmi2SetIntegerTYPE *set_integer, fmi2DoStepTYPE *do_step, fmi2GetRealTYPE *get_real, fmi2Component c,
    const fmi2ValueReference *vr_valve, size_t n_valve, const fmi2Integer *valves, double t, double h,
    const fmi2ValueReference *vr_real, size_t n_real, fmi2Real *reals, int *failed) {
    fmi2Status s = set_integer(c, vr_valve, n_valve, valves);
    if (s > fmi2Warning) {
        *failed = 0;
        return (int)s;
    }
    s = do_step(c, t, h, fmi2True);
    if (s > fmi2Warning) {
        *failed = 1;
        return (int)s;
    }
    s = get_real(c, vr_real, n_real, reals);
    if (s > fmi2Warning) {
        *failed = 2;
        return (int)s;
    }
    return (int)s;
}

/* Returned by airjet_master_period for a valve command that is not exactly -1, 0 or +1
 * (not an FMI status: nothing was called). */
#define AIRJET_BAD_COMMAND 100


/* The version of AirJetPeriod and of the kinds below: co_sim.Plant uses the library only if it
 * knows this version (a library left from an older build is not called with a wrong layout). */
#define AIRJET_PERIOD_VERSION 1
__attribute__((visibility("default"))) int airjet_master_period_version(void) { return AIRJET_PERIOD_VERSION; }

/*
 * One period from the caller's commands as given, in the staging buffer of element type
 * `kind` (1: int8, as airjet_ctrl's controllers give them; 4: int32, 8: int64, -8: double).  Each must be exactly -1, 0 or +1 (no truncation,
 * no wrap-around, no NaN); they are then written into p->valves and the period runs as
 * airjet_master_step.  A bad command returns AIRJET_BAD_COMMAND with its index in p->failed,
 * before any FMI call; an unknown kind returns it with p->failed = -1.
 */
__attribute__((visibility("default"))) int airjet_master_period(AirJetPeriod *p, int kind, double t, double h) {
    const size_t n = p->n_valve;
    size_t i;
    switch (kind) {
    case 1: {
        const signed char *v = (const signed char *)p->cmd_int8;
        for (i = 0; i < n; i++) {
            if (v[i] < -1 || v[i] > 1) break;
            p->valves[i] = (fmi2Integer)v[i];
        }
        break;
    }
    case 4: {
        const int *v = (const int *)p->cmd_int32;
        for (i = 0; i < n; i++) {
            if (v[i] < -1 || v[i] > 1) break;
            p->valves[i] = (fmi2Integer)v[i];
        }
        break;
    }
    case 8: {
        const long long *v = (const long long *)p->cmd_int64;
        for (i = 0; i < n; i++) {
            if (v[i] < -1 || v[i] > 1) break;
            p->valves[i] = (fmi2Integer)v[i];
        }
        break;
    }
    case -8: {
        const double *v = (const double *)p->cmd_double;
        for (i = 0; i < n; i++) {
            const double x = v[i];
            if (!(x == -1.0 || x == 0.0 || x == 1.0)) break; /* NaN too */
            p->valves[i] = (fmi2Integer)x;
        }
        break;
    }
    default:
        p->failed = -1;
        return AIRJET_BAD_COMMAND;
    }
    if (i < n) {
        p->failed = (int)i;
        return AIRJET_BAD_COMMAND;
    }
    return airjet_master_step(p->set_integer, p->do_step, p->get_real, p->c, p->vr_valve, n, p->valves, t, h,
                              p->vr_real, p->n_real, p->reals, &p->failed);
}

/*
 * One period of R plants of one FMU in one foreign call: for each plant r, the period of
 * airjet_master_period with its int8 commands (p[r]->cmd_int8, a row of the caller's (R, M)
 * array), from t[r] to t[r] + h[r]; then, when get_boolean is given, its n_sensor detectors
 * into sensors + r * n_sensor.  Each plant's own structure points its reals at its row of
 * the caller's (R, n_real) outputs.  On the first failure it returns the status (or
 * AIRJET_BAD_COMMAND) with the plant in *failed_plant and the call in p[r]->failed (3: the
 * detectors' fmi2GetBoolean); the plants before it have done their period, the ones after
 * it have not.
 */
__attribute__((visibility("default"))) int airjet_master_batch(AirJetPeriod *const *p, size_t n_plants,
                                                              const double *t, const double *h,
                                                              fmi2GetBooleanTYPE *get_boolean,
                                                              const fmi2ValueReference *vr_sensor, size_t n_sensor,
                                                              fmi2Boolean *sensors, size_t *failed_plant) {
    int worst = 0;
    size_t r;
    for (r = 0; r < n_plants; r++) {
        int s = airjet_master_period(p[r], 1, t[r], h[r]);
        if (s > fmi2Warning) {
            *failed_plant = r;
            return s;
        }
        if (get_boolean != NULL) {
            fmi2Status b = get_boolean(p[r]->c, vr_sensor, n_sensor, sensors + r * n_sensor);
            if (b > fmi2Warning) {
                p[r]->failed = 3;
                *failed_plant = r;
                return (int)b;
            }
            if ((int)b > s) s = (int)b;
        }
        if (s > worst) worst = s;
    }
    return worst;
}
