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
    double t0; /* the experiment's start: the sample instants are t0 + k AIRJET_POLICY_PERIOD */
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

/* A sampled system: its period is time, not a call.  The steps of the sample instants t0 + k T (T, the plant
 * FMU's period, AIRJET_POLICY_PERIOD) in [t, t + h), in order, with the inputs as set at t (held between
 * communication points); none when the step ends before the next instant, so a step cut off the grid holds the
 * outputs.  An instant within 1e-9 T of a communication point counts as on it.  0; -1 when the controller refused
 * its inputs; -2 when the step crosses more than CONTROLLER_MAX_INSTANTS instants (or its time is not finite). */
#define CONTROLLER_MAX_INSTANTS 1000000L
int controller_core_span(ControllerCore *core, double t, double h);

/* vr in [first, first + count) (a function: the bounds may be 0 for some controllers) */
int controller_in_range(unsigned vr, unsigned first, unsigned count);

#endif
