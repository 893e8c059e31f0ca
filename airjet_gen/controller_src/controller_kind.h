/*
 * The exported controller FMU's kind (AirJetController, FMI 2.0 fmi2_controller.c and 3.0 fmi3_controller.c) on
 * the instance layer of every exported FMU (fmu_shell.h): its Dynamic (what an FMU state holds: the step count,
 * the commands held, the controller's memory), its inputs and its period.  The variables' table is generated
 * from the same list as the model description (fmi2_controller_vars.h or fmi3_controller_vars.h: CONTROLLER_VARS),
 * which the including file includes first, with KIND_MAGIC and AIRJET_SHELL.
 */
#ifndef AIRJET_CONTROLLER_KIND_H
#define AIRJET_CONTROLLER_KIND_H

#include "airjet_controller.h"
#include "airjet_policy.h"
#include "fmi2_shell_state.h"

#include <stdint.h>

#define KIND_PERIOD AIRJET_POLICY_PERIOD
#ifndef KIND_GUID
#define KIND_GUID AIRJET_POLICY_GUID
#endif
#define N_REAL AIRJET_POLICY_N_REAL_INPUTS
#define N_BOOL AIRJET_POLICY_N_BOOLEAN_INPUTS

typedef struct {
    DYNAMIC_HEADER;
    struct {
        int32_t done; /* a controller's run never ends */
    } ep;
    int64_t steps;
    int8_t valves[AIRJET_POLICY_N_NOZZLES];
    airjet_controller_state memory;
} Dynamic;

typedef struct {
    double real_in[N_REAL > 0 ? N_REAL : 1]; /* SI: m, rad, m/s, rad/s */
    uint8_t bool_in[N_BOOL > 0 ? N_BOOL : 1];
} Inputs;

#include AIRJET_SHELL

static const ShellVar kind_table[] = {CONTROLLER_VARS};

KIND_TABLE(kind_table)

static int kind_fresh(Dynamic *d) {
    airjet_controller_reset(&d->memory);
    return 0;
}

static void kind_begin(Instance *c) { (void)c; }
static int kind_fits(const Dynamic *d) { return d->steps >= 0 && d->ep.done == 0; }
static void kind_take_tables(Dynamic *into, const Dynamic *file) { (void)into, (void)file; }
static void kind_restored(Dynamic *d) { (void)d; }

/* One period: from the second on, the inputs (SI) in the controller's units and its commands as the outputs; the
 * first instant's inputs are no sample (masters differ on what they pass first), so the valves stay closed. */
static const char *kind_period(Instance *c) {
    if (c->d.steps > 0) {
        static const double to_obs[AIRJET_OBS_FIELDS] = {1e3, 1e3, 1.0, 1e3, 1e3, 1.0}; /* mm, rad, mm/s, rad/s */
        double obs[AIRJET_OBS_FIELDS];
        int k;
        for (k = 0; k < AIRJET_OBS_FIELDS; ++k) obs[k] = k < N_REAL ? c->in.real_in[k] * to_obs[k] : 0.0;
        if (airjet_controller_step(&AIRJET_POLICY, &c->d.memory, obs, c->in.bool_in, c->d.valves) != 0)
            return "the controller refused its inputs";
    }
    c->d.steps += 1;
    return NULL;
}

#endif
