/*
 * The FMI 2.0 co-simulation wrapper of AirJet's learning cells: the whole surface's cells in one
 * controller FMU, whose tables learn during the co-simulation (airjet export --as fmu --learning).
 *
 * One simulation run is one learning episode of the conveying-local task.  Each fmi2DoStep(t, h)
 * takes the inputs set before it (the plant's detectors sensor[j] and its position x, y, m) and
 * holds the command it computes as the output valve[i] for the next period: in a master that
 * exchanges values between steps (Jacobi: libcosim, fmpy's SSP runner), the plant applies over
 * period k the command of the sample at t_(k-1), AirJet's command_delay = 1.  Step by step:
 *
 *   step 0      the inputs are not a sample (masters differ on what they pass first): nothing;
 *   step 1      if the position has left the surface, the episode is over; else every cell's
 *               first call (AJ_CELL_START) on its detector bits;
 *   step k > 1  the reward of the period that ended (eq. 13 of the paper, from x and y) and the
 *               episode's end (the centre left the surface: terminal; max_periods periods: the
 *               time limit), then every cell's period call (learning_cell.h): it learns the period
 *               that ended and, unless the episode ended, chooses its next command.
 *
 * After the end the valves stay closed and nothing changes; the output `done` says so.
 * The tables outlive the run in two ways: the FMU state (fmi2GetFMUstate / fmi2SerializeFMUstate:
 * every cell's tables, settings and episode count, and the run's step), and the string parameters
 * tables_in (read when initialization ends) and tables_out (written when the episode ends, or at
 * fmi2Terminate if it has not), files of the same serialized state, so that any master can run
 * episode after episode, each a run of its own.
 *
 * The instance, its checks, the FMU states and the tables files are fmi2_shell.h's.
 */
#define AIRJET_SHELL "fmi2_shell.h"
#include "learning_surface.h"

#define VR_X 0u
#define VR_Y 1u
#define VR_REWARD 2u
#define VR_SENSOR0 3u
#define VR_DONE (VR_SENSOR0 + N_DET)
#define VR_LEARNING (VR_DONE + 1u)
#define VR_VALVE0 (VR_LEARNING + 1u)
#define VR_SEED (VR_VALVE0 + N_CELLS)
#define VR_MAX_PERIODS (VR_SEED + 1u)
#define VR_EPISODE (VR_MAX_PERIODS + 1u)
#define VR_TABLES_IN (VR_EPISODE + 1u)
#define VR_TABLES_OUT (VR_TABLES_IN + 1u)

/* -- values ----------------------------------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *c = checked(comp, "fmi2GetReal", ANY);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2GetReal", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_X) value[i] = c->in.x;
        else if (vr[i] == VR_Y) value[i] = c->in.y;
        else if (vr[i] == VR_REWARD) value[i] = c->d.ep.reward;
        else return bad_vr(c, "fmi2GetReal", vr[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    Instance *c = checked(comp, "fmi2GetInteger", ANY);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2GetInteger", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= VR_VALVE0 && vr[i] - VR_VALVE0 < N_CELLS) value[i] = c->d.valves[vr[i] - VR_VALVE0];
        else if (vr[i] == VR_SEED) value[i] = c->d.seed;
        else if (vr[i] == VR_MAX_PERIODS) value[i] = c->d.max_periods;
        else if (vr[i] == VR_EPISODE) value[i] = c->d.episode;
        else return bad_vr(c, "fmi2GetInteger", vr[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Instance *c = checked(comp, "fmi2GetBoolean", ANY);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2GetBoolean", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= VR_SENSOR0 && vr[i] - VR_SENSOR0 < N_DET) value[i] = c->in.sensor[vr[i] - VR_SENSOR0];
        else if (vr[i] == VR_DONE) value[i] = c->d.ep.done ? fmi2True : fmi2False;
        else if (vr[i] == VR_LEARNING) value[i] = c->d.learning ? fmi2True : fmi2False;
        else return bad_vr(c, "fmi2GetBoolean", vr[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    return get_paths2(comp, vr, nvr, value, VR_TABLES_IN, VR_TABLES_OUT);
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *c = checked(comp, "fmi2SetReal", SETTABLE);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2SetReal", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i)
        if (vr[i] != VR_X && vr[i] != VR_Y) return bad_vr(c, "fmi2SetReal", vr[i]);
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_X) c->in.x = value[i];
        else c->in.y = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    Instance *c = checked(comp, "fmi2SetInteger", SETTABLE);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2SetInteger", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] != VR_SEED && vr[i] != VR_MAX_PERIODS) return bad_vr(c, "fmi2SetInteger", vr[i]);
        if (!(FIXED & BIT(c->state))) {
            logf_(c, fmi2Error, "fmi2SetInteger: seed and max_periods are fixed parameters: set them before "
                                "initialization ends");
            return fmi2Error;
        }
        if ((vr[i] == VR_SEED && value[i] < 0) || (vr[i] == VR_MAX_PERIODS && value[i] < 1)) {
            logf_(c, fmi2Error, "fmi2SetInteger: seed must be >= 0 and max_periods >= 1");
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_SEED) c->d.seed = value[i];
        else c->d.max_periods = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Instance *c = checked(comp, "fmi2SetBoolean", SETTABLE);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2SetBoolean", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        const int sensor = vr[i] >= VR_SENSOR0 && vr[i] - VR_SENSOR0 < N_DET;
        if (!sensor && vr[i] != VR_LEARNING) return bad_vr(c, "fmi2SetBoolean", vr[i]);
        if (!sensor && !(FIXED & BIT(c->state))) {
            logf_(c, fmi2Error, "fmi2SetBoolean: learning is a fixed parameter: set it before initialization ends");
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_LEARNING) c->d.learning = value[i] ? 1 : 0;
        else c->in.sensor[vr[i] - VR_SENSOR0] = value[i] ? 1u : 0u;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    return set_paths2(comp, vr, nvr, value, VR_TABLES_IN, VR_TABLES_OUT);
}
