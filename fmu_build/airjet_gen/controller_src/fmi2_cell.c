/*
 * One learning cell as an FMI 2.0 co-simulation FMU (AirJetLearningCell): the smart surface's
 * decentralized loop with one FMU per cell (airjet export --as ssp --learning --per-cell).
 *
 * Inputs: the cell's five detector bits bit[1..5] (its view, ordered along its nozzle's +axis; a
 * bit with no detector stays unconnected, false), and from the reward FMU (fmi2_reward.c) the
 * broadcast `call`, `flags` and `reward` of the period call due.  Output: its valve command.
 * Parameters: `cell` (its index on the surface: its share of each period's variates), `seed`,
 * `learning`, and the tables files `tables_in` / `tables_out` (one cell's state).
 *
 * Timing in a Jacobi master: the reward FMU's outputs at t_k come from its sample at t_(k-1), one
 * period behind the detectors.  So at each step the cell makes the call due with the bits it
 * received at the step before (the sample the reward belongs to), then keeps the bits it gets now:
 * a command acts two periods after its sample (AirJet's command_delay = 2), and the cells learn
 * exactly what AirJet's loop learns under that delay.
 */
#define KIND_MAGIC 0x414c434cu /* "ALCL" */
#define AIRJET_SHELL "fmi2_shell.h"
#include "cell_kind.h"

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *c = checked(comp, "fmi2GetReal", ANY);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2GetReal", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] != VR_REWARD) return bad_vr(c, "fmi2GetReal", vr[i]);
        value[i] = c->in.reward;
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    Instance *c = checked(comp, "fmi2GetInteger", ANY);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2GetInteger", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_VALVE) value[i] = c->d.valve;
        else if (vr[i] == VR_FLAGS) value[i] = c->in.flags;
        else if (vr[i] == VR_CELL) value[i] = c->d.cell;
        else if (vr[i] == VR_SEED) value[i] = c->d.seed;
        else return bad_vr(c, "fmi2GetInteger", vr[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Instance *c = checked(comp, "fmi2GetBoolean", ANY);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2GetBoolean", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] < VR_BIT0 + 5u) value[i] = c->in.bit[vr[i] - VR_BIT0];
        else if (vr[i] == VR_CALL) value[i] = c->in.call;
        else if (vr[i] == VR_LEARNING) value[i] = c->d.learning ? fmi2True : fmi2False;
        else if (vr[i] == VR_DONE) value[i] = c->d.ep.done ? fmi2True : fmi2False;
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
        if (vr[i] != VR_REWARD) return bad_vr(c, "fmi2SetReal", vr[i]);
    for (i = 0; i < nvr; ++i) c->in.reward = value[i];
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    Instance *c = checked(comp, "fmi2SetInteger", SETTABLE);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2SetInteger", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_FLAGS) {
            if (value[i] < 0 || value[i] > 7) {
                logf_(c, fmi2Error, "fmi2SetInteger: flags: expected 0 .. 7 (start 1, end 2, terminal 4)");
                return fmi2Error;
            }
            continue;
        }
        if (vr[i] != VR_CELL && vr[i] != VR_SEED) return bad_vr(c, "fmi2SetInteger", vr[i]);
        if (!(FIXED & BIT(c->state))) {
            logf_(c, fmi2Error, "fmi2SetInteger: cell and seed are fixed parameters: set them before "
                                "initialization ends");
            return fmi2Error;
        }
        if ((vr[i] == VR_CELL && (value[i] < 0 || value[i] >= (int32_t)AIRJET_LEARNING_N_CELLS)) ||
            (vr[i] == VR_SEED && value[i] < 0)) {
            logf_(c, fmi2Error, "fmi2SetInteger: cell must be a cell of the surface and seed >= 0");
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_FLAGS) c->in.flags = value[i];
        else if (vr[i] == VR_CELL) c->d.cell = value[i];
        else c->d.seed = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Instance *c = checked(comp, "fmi2SetBoolean", SETTABLE);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2SetBoolean", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= VR_BIT0 + 5u && vr[i] != VR_CALL && vr[i] != VR_LEARNING)
            return bad_vr(c, "fmi2SetBoolean", vr[i]);
        if (vr[i] == VR_LEARNING && !(FIXED & BIT(c->state))) {
            logf_(c, fmi2Error, "fmi2SetBoolean: learning is a fixed parameter: set it before initialization ends");
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; ++i) {
        if (vr[i] == VR_CALL) c->in.call = value[i] ? 1u : 0u;
        else if (vr[i] == VR_LEARNING) c->d.learning = value[i] ? 1 : 0;
        else c->in.bit[vr[i] - VR_BIT0] = value[i] ? 1u : 0u;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    return set_paths2(comp, vr, nvr, value, VR_TABLES_IN, VR_TABLES_OUT);
}
