/*
 * The conveying task's reward as an FMI 2.0 co-simulation FMU (AirJetReward): eq. (13) of the paper
 * and the episode's end from the plant's x and y, broadcast to the learning cells of the
 * one-FMU-per-cell loop (fmi2_cell.c).
 *
 * Each fmi2DoStep takes the sample set before it and outputs, for the next exchange, whether the
 * cells' period call is due (`call`), its `flags` (start 1, end 2, terminal 4: learning_cell.h) and
 * the `reward` of the period that ended: the episode's clock of conveying_episode.h, the one the
 * surface's learning FMU runs.  Parameter: `max_periods`, the episode's time limit.
 */
#define KIND_MAGIC 0x414c5257u /* "ALRW" */
#define AIRJET_SHELL "fmi2_shell.h"
#include "reward_kind.h"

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
        if (vr[i] == VR_FLAGS) value[i] = c->d.flags;
        else if (vr[i] == VR_MAX_PERIODS) value[i] = c->d.max_periods;
        else return bad_vr(c, "fmi2GetInteger", vr[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Instance *c = checked(comp, "fmi2GetBoolean", ANY);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2GetBoolean", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_CALL) value[i] = c->d.call ? fmi2True : fmi2False;
        else if (vr[i] == VR_DONE) value[i] = c->d.ep.done ? fmi2True : fmi2False;
        else return bad_vr(c, "fmi2GetBoolean", vr[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    Instance *c = checked(comp, "fmi2GetString", ANY);
    if (c == NULL || bad_refs(c, "fmi2GetString", vr, nvr, value)) return fmi2Error;
    return nvr ? bad_vr(c, "fmi2GetString", vr[0]) : fmi2OK;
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
    Instance *c = checked(comp, "fmi2SetInteger", FIXED);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2SetInteger", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] != VR_MAX_PERIODS) return bad_vr(c, "fmi2SetInteger", vr[i]);
        if (value[i] < 1) {
            logf_(c, fmi2Error, "fmi2SetInteger: max_periods must be >= 1");
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; ++i) c->d.max_periods = value[i];
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Instance *c = checked(comp, "fmi2SetBoolean", SETTABLE);
    if (c == NULL || bad_refs(c, "fmi2SetBoolean", vr, nvr, value)) return fmi2Error;
    return nvr ? bad_vr(c, "fmi2SetBoolean", vr[0]) : fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    Instance *c = checked(comp, "fmi2SetString", SETTABLE);
    if (c == NULL || bad_refs(c, "fmi2SetString", vr, nvr, value)) return fmi2Error;
    return nvr ? bad_vr(c, "fmi2SetString", vr[0]) : fmi2OK;
}
