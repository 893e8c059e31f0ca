/*
 * The FMI 3.0 co-simulation wrapper of an exported AirJet controller: the same controller,
 * the same timing and the same checks as fmi2_controller.c (read its header comment).
 *
 * The variables (generated into fmi3_controller_vars.h from the same tables as the model
 * description): the independent time, the inputs named after the plant FMU's outputs (x ...
 * omega, or the detectors as the array sensor[D] or as the scalars sensor_1 ...), and the
 * commands as the array valve[M] or as the scalars valve_1 ... .  The FMI 3.0 functions a
 * co-simulation controller has no use for are generated stubs that log and fail
 * (fmi3_controller_stubs.c).  The instance, its checks and the FMU states: fmu_shell.h, fmi3_shell.h.
 */
#define KIND_MAGIC 0x41433330u /* "AC30" */
#define AIRJET_SHELL "fmi3_shell.h"
#include "fmi3_controller_vars.h" /* the table, and KIND_GUID: the instantiation token */
#include "controller_kind.h"
