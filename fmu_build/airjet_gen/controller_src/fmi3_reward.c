/*
 * The conveying task's reward as an FMI 3.0 co-simulation FMU (AirJetReward, FMI 3.0): the reward, the call and
 * the flags of fmi2_reward.c (read its header comment) with FMI 3.0's types: the inputs x, y (Float64, m), the
 * outputs reward (Float64), call and done (Boolean), flags (Int32), the parameter max_periods (Int32).
 */
#define KIND_MAGIC 0x414c5233u /* "ALR3" */
#define AIRJET_SHELL "fmi3_shell.h"
#include "reward_kind.h"

#define VR_TIME 7u

static size_t n_float64(fmi3ValueReference vr) { return (vr <= VR_REWARD || vr == VR_TIME) ? 1u : 0u; }
static size_t n_boolean(fmi3ValueReference vr) { return (vr == VR_CALL || vr == VR_DONE) ? 1u : 0u; }
static size_t n_int32(fmi3ValueReference vr) { return (vr == VR_FLAGS || vr == VR_MAX_PERIODS) ? 1u : 0u; }

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    VALUES("fmi3GetFloat64", n_float64, ANY)
    for (i = 0; i < nvr; ++i)
        values[i] = vr[i] == VR_X ? c->in.x : vr[i] == VR_Y ? c->in.y : vr[i] == VR_TIME ? c->time : c->d.ep.reward;
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    VALUES("fmi3SetFloat64", n_float64, SETTABLE)
    for (i = 0; i < nvr; ++i)
        if (vr[i] != VR_X && vr[i] != VR_Y)
            return (fmi3Status)bad_vr(c, "fmi3SetFloat64 (reward and time are not inputs)", vr[i]);
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_X) c->in.x = values[i];
        else c->in.y = values[i];
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues) {
    VALUES("fmi3GetBoolean", n_boolean, ANY)
    for (i = 0; i < nvr; ++i)
        values[i] = (vr[i] == VR_CALL ? c->d.call : c->d.ep.done) ? fmi3True : fmi3False;
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
    VALUES("fmi3GetInt32", n_int32, ANY)
    for (i = 0; i < nvr; ++i) values[i] = vr[i] == VR_FLAGS ? c->d.flags : c->d.max_periods;
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
    VALUES("fmi3SetInt32", n_int32, FIXED)
    for (i = 0; i < nvr; ++i) {
        if (vr[i] != VR_MAX_PERIODS) return (fmi3Status)bad_vr(c, "fmi3SetInt32 (flags is an output)", vr[i]);
        if (values[i] < 1) {
            logf_(c, fmi3Error, "fmi3SetInt32: max_periods must be >= 1");
            return fmi3Error;
        }
    }
    for (i = 0; i < nvr; ++i) c->d.max_periods = values[i];
    return fmi3OK;
}
