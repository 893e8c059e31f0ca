/*
 * One learning cell as an FMI 3.0 co-simulation FMU (AirJetLearningCell, FMI 3.0): the cell of fmi2_cell.c (read
 * its header comment for the timing) with FMI 3.0's types: the inputs bit_1 .. bit_5 and call (Boolean), reward
 * (Float64) and flags (Int32), the output valve (Int8) and done (Boolean), the parameters cell and seed (Int32),
 * learning (Boolean), tables_in and tables_out (String).
 */
#define KIND_MAGIC 0x414c4333u /* "ALC3" */
#define AIRJET_SHELL "fmi3_shell.h"
#include "cell_kind.h"

#define VR_TIME 15u

static size_t n_float64(fmi3ValueReference vr) { return (vr == VR_REWARD || vr == VR_TIME) ? 1u : 0u; }
static size_t n_boolean(fmi3ValueReference vr) {
    return (vr < VR_BIT0 + 5u || vr == VR_CALL || vr == VR_LEARNING || vr == VR_DONE) ? 1u : 0u;
}
static size_t n_int8(fmi3ValueReference vr) { return vr == VR_VALVE ? 1u : 0u; }
static size_t n_int32(fmi3ValueReference vr) { return (vr == VR_FLAGS || vr == VR_CELL || vr == VR_SEED) ? 1u : 0u; }
static size_t n_string(fmi3ValueReference vr) { return (vr == VR_TABLES_IN || vr == VR_TABLES_OUT) ? 1u : 0u; }

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    VALUES("fmi3GetFloat64", n_float64, ANY)
    for (i = 0; i < nvr; ++i) values[i] = vr[i] == VR_TIME ? c->time : c->in.reward;
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    VALUES("fmi3SetFloat64", n_float64, SETTABLE)
    for (i = 0; i < nvr; ++i)
        if (vr[i] != VR_REWARD) return (fmi3Status)bad_vr(c, "fmi3SetFloat64 (time is not an input)", vr[i]);
    for (i = 0; i < nvr; ++i) c->in.reward = values[i];
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues) {
    VALUES("fmi3GetBoolean", n_boolean, ANY)
    for (i = 0; i < nvr; ++i) {
        int v;
        if (vr[i] < VR_BIT0 + 5u) v = c->in.bit[vr[i] - VR_BIT0];
        else if (vr[i] == VR_CALL) v = c->in.call;
        else if (vr[i] == VR_LEARNING) v = c->d.learning;
        else v = c->d.ep.done;
        values[i] = v ? fmi3True : fmi3False;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues) {
    VALUES("fmi3SetBoolean", n_boolean, SETTABLE)
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_DONE) return (fmi3Status)bad_vr(c, "fmi3SetBoolean (done is an output)", vr[i]);
        if (vr[i] == VR_LEARNING && !(FIXED & BIT(c->state))) {
            logf_(c, fmi3Error, "fmi3SetBoolean: learning is a fixed parameter: set it before initialization ends");
            return fmi3Error;
        }
    }
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_CALL) c->in.call = values[i] ? 1u : 0u;
        else if (vr[i] == VR_LEARNING) c->d.learning = values[i] ? 1 : 0;
        else c->in.bit[vr[i] - VR_BIT0] = values[i] ? 1u : 0u;
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt8(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int8 values[],
                       size_t nValues) {
    VALUES("fmi3GetInt8", n_int8, ANY)
    for (i = 0; i < nvr; ++i) values[i] = c->d.valve;
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
    VALUES("fmi3GetInt32", n_int32, ANY)
    for (i = 0; i < nvr; ++i) values[i] = vr[i] == VR_FLAGS ? c->in.flags : vr[i] == VR_CELL ? c->d.cell : c->d.seed;
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
    VALUES("fmi3SetInt32", n_int32, SETTABLE)
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_FLAGS) {
            if (values[i] < 0 || values[i] > 7) {
                logf_(c, fmi3Error, "fmi3SetInt32: flags: expected 0 .. 7 (start 1, end 2, terminal 4)");
                return fmi3Error;
            }
            continue;
        }
        if (!(FIXED & BIT(c->state))) {
            logf_(c, fmi3Error, "fmi3SetInt32: cell and seed are fixed parameters: set them before initialization "
                                "ends");
            return fmi3Error;
        }
        if ((vr[i] == VR_CELL && (values[i] < 0 || values[i] >= (int32_t)AIRJET_LEARNING_N_CELLS)) ||
            (vr[i] == VR_SEED && values[i] < 0)) {
            logf_(c, fmi3Error, "fmi3SetInt32: cell must be a cell of the surface and seed >= 0");
            return fmi3Error;
        }
    }
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_FLAGS) c->in.flags = values[i];
        else if (vr[i] == VR_CELL) c->d.cell = values[i];
        else c->d.seed = values[i];
    }
    return fmi3OK;
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3String values[],
                         size_t nValues) {
    VALUES("fmi3GetString", n_string, ANY)
    (void)i;
    return (fmi3Status)get_paths(c, "fmi3GetString", vr, nvr, values, VR_TABLES_IN, VR_TABLES_OUT);
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3String values[],
                         size_t nValues) {
    VALUES("fmi3SetString", n_string, FIXED)
    (void)i;
    return (fmi3Status)set_paths(c, "fmi3SetString", vr, nvr, values, VR_TABLES_IN, VR_TABLES_OUT);
}
