/*
 * The FMI 2.0 co-simulation wrapper of an exported AirJet controller.
 *
 * Inputs are named after the plant FMU's outputs (x, y, theta, vx, vy, omega in SI, or
 * sensor[j]), outputs are valve[i], so the two FMUs connect name to name.  A sampled system:
 * its period is time, not a call.  At each sample instant t_k = t0 + k T (T the plant FMU's
 * period, t0 the experiment's start) that a step covers, it samples the inputs (as set at the
 * step's start) and holds the command it computes as the output until the next instant
 * (fmu_shell.h: shell_step): in a master that exchanges values every period (Jacobi, as fmpy's
 * SSP runner and libcosim do), the plant applies over period k the command of the sample
 * taken at t_(k-1), one period of computation delay; a step cut off the grid changes nothing
 * until the next instant.  The first instant's inputs are not a sample (masters differ on
 * what they pass before the first exchange: zeros, start values), so the valves stay closed
 * over it.
 *
 * Every call checks its instance and its arguments; a bad call gets fmi2Error and a log message, never a
 * crash.  The instance, its checks, the values (through the generated table fmi2_controller_vars.h) and the
 * FMU states are the instance layer's of every exported FMU (fmu_shell.h, fmi2_shell.h).
 */
#define KIND_MAGIC 0x41434f4eu /* "ACON" */
#define AIRJET_SHELL "fmi2_shell.h"
#include "fmi2_controller_vars.h"
#include "controller_kind.h"
