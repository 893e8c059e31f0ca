/*
 * The FMI 3.0 co-simulation wrapper of the surface's learning cells (AirJetLearningController, FMI 3.0):
 * the run, the timing and the tables of fmi2_learning.c (read its header comment), with FMI 3.0's
 * arrays: the inputs x, y (Float64, m) and sensor (Boolean[D]), the outputs valve (Int8[M]), reward,
 * done and episode, the parameters learning, seed, max_periods, tables_in, tables_out.  They connect
 * name to name with the plant FMU's FMI 3.0 build (valve and sensor as arrays).
 */
#define KIND_MAGIC 0x414c3333u /* "AL33" */
#define AIRJET_SHELL "fmi3_shell.h"
#include "learning_surface.h"

#define VR_X 0u
#define VR_Y 1u
#define VR_REWARD 2u
#define VR_SENSOR 3u
#define VR_DONE 4u
#define VR_LEARNING 5u
#define VR_VALVE 6u
#define VR_SEED 7u
#define VR_MAX_PERIODS 8u
#define VR_EPISODE 9u
#define VR_TABLES_IN 10u
#define VR_TABLES_OUT 11u
#define VR_TIME 12u

static size_t n_float64(fmi3ValueReference vr) { return (vr <= VR_REWARD || vr == VR_TIME) ? 1u : 0u; }
static size_t n_boolean(fmi3ValueReference vr) {
    return vr == VR_SENSOR ? (size_t)N_DET : (vr == VR_DONE || vr == VR_LEARNING) ? 1u : 0u;
}
static size_t n_int8(fmi3ValueReference vr) { return vr == VR_VALVE ? (size_t)N_CELLS : 0u; }
static size_t n_int32(fmi3ValueReference vr) { return (vr >= VR_SEED && vr <= VR_EPISODE) ? 1u : 0u; }
static size_t n_string(fmi3ValueReference vr) { return (vr == VR_TABLES_IN || vr == VR_TABLES_OUT) ? 1u : 0u; }

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    VALUES("fmi3GetFloat64", n_float64, ANY)
    for (i = 0; i < nvr; ++i)
        values[k++] = vr[i] == VR_X ? c->in.x : vr[i] == VR_Y ? c->in.y : vr[i] == VR_TIME ? c->time : c->d.ep.reward;
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    VALUES("fmi3SetFloat64", n_float64, SETTABLE)
    for (i = 0; i < nvr; ++i)
        if (vr[i] == VR_REWARD || vr[i] == VR_TIME)
            return (fmi3Status)bad_vr(c, "fmi3SetFloat64 (reward and time are not inputs)", vr[i]);
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_X) c->in.x = values[k++];
        else c->in.y = values[k++];
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues) {
    VALUES("fmi3GetBoolean", n_boolean, ANY)
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_SENSOR) {
            size_t j;
            for (j = 0; j < N_DET; j++) values[k++] = c->in.sensor[j] ? fmi3True : fmi3False;
        } else {
            values[k++] = (vr[i] == VR_DONE ? c->d.ep.done : c->d.learning) ? fmi3True : fmi3False;
        }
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
        if (vr[i] == VR_SENSOR) {
            size_t j;
            for (j = 0; j < N_DET; j++) c->in.sensor[j] = values[k++] ? 1u : 0u;
        } else {
            c->d.learning = values[k++] ? 1 : 0;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt8(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int8 values[],
                       size_t nValues) {
    VALUES("fmi3GetInt8", n_int8, ANY)
    for (i = 0; i < nvr; ++i) {
        size_t j;
        for (j = 0; j < N_CELLS; j++) values[k++] = c->d.valves[j];
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
    VALUES("fmi3GetInt32", n_int32, ANY)
    for (i = 0; i < nvr; ++i)
        values[k++] = vr[i] == VR_SEED ? c->d.seed : vr[i] == VR_MAX_PERIODS ? c->d.max_periods : c->d.episode;
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
    VALUES("fmi3SetInt32", n_int32, FIXED)
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_EPISODE) return (fmi3Status)bad_vr(c, "fmi3SetInt32 (episode is an output)", vr[i]);
        if ((vr[i] == VR_SEED && values[i] < 0) || (vr[i] == VR_MAX_PERIODS && values[i] < 1)) {
            logf_(c, fmi3Error, "fmi3SetInt32: seed must be >= 0 and max_periods >= 1");
            return fmi3Error;
        }
    }
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_SEED) c->d.seed = values[k++];
        else c->d.max_periods = values[k++];
    }
    return fmi3OK;
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3String values[],
                         size_t nValues) {
    VALUES("fmi3GetString", n_string, ANY)
    (void)k, (void)i;
    return (fmi3Status)get_paths(c, "fmi3GetString", vr, nvr, values, VR_TABLES_IN, VR_TABLES_OUT);
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3String values[],
                         size_t nValues) {
    VALUES("fmi3SetString", n_string, FIXED)
    (void)k, (void)i;
    return (fmi3Status)set_paths(c, "fmi3SetString", vr, nvr, values, VR_TABLES_IN, VR_TABLES_OUT);
}
