/* The part of an exported controller's FMU that FMI 2.0 and 3.0 share: see controller_core.h. */
#include "controller_core.h"

#include <math.h>
#include <string.h>

const char *controller_state_name(ControllerState s)
{
    switch (s) {
    case S_INSTANTIATED: return "Instantiated";
    case S_INITIALIZATION: return "Initialization Mode";
    case S_STEPPING: return "Step Mode";
    case S_TERMINATED: return "Terminated";
    default: return "Error";
    }
}

void controller_core_clear(ControllerCore *core)
{
    memset(core->real_in, 0, sizeof core->real_in);
    memset(core->bool_in, 0, sizeof core->bool_in);
    memset(core->valves, 0, sizeof core->valves);
    core->steps = 0;
    core->time = 0.0;
    core->t0 = 0.0;
    airjet_controller_reset(&core->memory);
}

int controller_core_step(ControllerCore *core)
{
    if (core->steps > 0) {
        /* the plant's outputs (SI) in the controller's units: mm, rad, mm/s, rad/s */
        static const double to_obs[AIRJET_OBS_FIELDS] = {1e3, 1e3, 1.0, 1e3, 1e3, 1.0};
        double obs[AIRJET_OBS_FIELDS];
        int k;
        for (k = 0; k < AIRJET_OBS_FIELDS; ++k) {
            obs[k] = k < AIRJET_POLICY_N_REAL_INPUTS ? core->real_in[k] * to_obs[k] : 0.0;
        }
        if (airjet_controller_step(&AIRJET_POLICY, &core->memory, obs, core->bool_in, core->valves) != 0) {
            core->state = S_ERROR;
            return -1;
        }
    }
    core->steps += 1;
    return 0;
}

static long instants_before(const ControllerCore *core, double t)
{
    return (long)ceil((t - core->t0) / AIRJET_POLICY_PERIOD - 1e-9);
}

int controller_core_span(ControllerCore *core, double t, double h)
{
    const double first = (t - core->t0) / AIRJET_POLICY_PERIOD, last = (t + h - core->t0) / AIRJET_POLICY_PERIOD;
    long k, end;
    if (!(fabs(first) < 1e15 && fabs(last) < 1e15) || last - first > (double)CONTROLLER_MAX_INSTANTS + 1) return -2;
    for (k = instants_before(core, t), end = instants_before(core, t + h); k < end; ++k) {
        if (controller_core_step(core) != 0) return -1;
    }
    return 0;
}

int controller_in_range(unsigned vr, unsigned first, unsigned count)
{
    return vr >= first && vr - first < count;
}
