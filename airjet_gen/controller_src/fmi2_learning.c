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
