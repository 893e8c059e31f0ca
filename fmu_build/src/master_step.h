/*
 * The master's crossing (master_step.c): one plant's fixed period arguments and the batch call,
 * shared with the learning lockstep (lockstep.c).
 */
#ifndef AIRJET_MASTER_STEP_H
#define AIRJET_MASTER_STEP_H

#include <stddef.h>

#include "fmi2FunctionTypes.h"

/* Everything of one plant's period that does not change from one period to the next, filled
 * once by co_sim.Plant: one pointer crosses from Python per period instead of thirteen. */
typedef struct {
    fmi2SetIntegerTYPE *set_integer;
    fmi2DoStepTYPE *do_step;
    fmi2GetRealTYPE *get_real;
    fmi2Component c;
    const fmi2ValueReference *vr_valve;
    size_t n_valve;
    fmi2Integer *valves; /* the checked commands, as the FMU takes them */
    const fmi2ValueReference *vr_real;
    size_t n_real;
    fmi2Real *reals;
    int failed; /* out: which call failed (0, 1, 2), or the index of a bad command */
    const void *cmd_int32, *cmd_int64, *cmd_double, *cmd_int8; /* the caller's commands, by element type */
} AirJetPeriod;

int airjet_master_batch(AirJetPeriod *const *p, size_t n_plants, const double *t, const double *h,
                        fmi2GetBooleanTYPE *get_boolean, const fmi2ValueReference *vr_sensor, size_t n_sensor,
                        fmi2Boolean *sensors, size_t *failed_plant);

#endif
