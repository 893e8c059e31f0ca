/*
 * What the FMI 2.0 and FMI 3.0 wrappers of an exported controller share: the instance's
 * state machine, its inputs and outputs, and the sampling rule of each step (see the header
 * comment of fmi2_controller.c).  Not part of the freestanding controller.
 */
#ifndef AIRJET_CONTROLLER_CORE_H
#define AIRJET_CONTROLLER_CORE_H

#include "airjet_controller.h"
#include "airjet_policy.h"

typedef enum { S_INSTANTIATED, S_INITIALIZATION, S_STEPPING, S_TERMINATED, S_ERROR } ControllerState;
#define STATE_BIT(s) (1u << (s))
#define ALL_STATES 0x1fu

typedef struct {
    ControllerState state;
    long steps;
    double time;
    double real_in[AIRJET_POLICY_N_REAL_INPUTS > 0 ? AIRJET_POLICY_N_REAL_INPUTS : 1];  /* SI */
    uint8_t bool_in[AIRJET_POLICY_N_BOOLEAN_INPUTS > 0 ? AIRJET_POLICY_N_BOOLEAN_INPUTS : 1];
    int8_t valves[AIRJET_POLICY_N_NOZZLES];
    airjet_controller_state memory;
} ControllerCore;

/* "Instantiated", "Initialization Mode", "Step Mode", "Terminated", "Error" */
const char *controller_state_name(ControllerState s);

/* Inputs, outputs, memory and step count back to their start. */
void controller_core_clear(ControllerCore *core);

/* One step: from the second on, the inputs (SI) in the controller's units, the controller's
 * commands as the outputs; the first step keeps the valves closed.  0, or -1 when the
 * controller refused its inputs. */
int controller_core_step(ControllerCore *core);

/* vr in [first, first + count) (a function: the bounds may be 0 for some controllers) */
int controller_in_range(unsigned vr, unsigned first, unsigned count);

#endif
