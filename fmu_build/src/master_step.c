/*
 * One period of the co-simulation master in one foreign call: set all valves, do the step,
 * read all real outputs, through the FMU's own FMI 2.0 functions (passed as pointers).
 * Built as build/libairjet_step.so for co_sim.Plant; it saves the Python-to-C crossings of
 * three separate calls, not any FMI call.  Not part of any FMU.
 */
#include <stddef.h>

#include "fmi2FunctionTypes.h"

__attribute__((visibility("default"))) int airjet_master_step(
    fmi2SetIntegerTYPE *set_integer, fmi2DoStepTYPE *do_step, fmi2GetRealTYPE *get_real, fmi2Component c,
    const fmi2ValueReference *vr_valve, size_t n_valve, const fmi2Integer *valves, double t, double h,
    const fmi2ValueReference *vr_real, size_t n_real, fmi2Real *reals, int *failed) {
    fmi2Status s = set_integer(c, vr_valve, n_valve, valves);
    if (s > fmi2Warning) {
        *failed = 0;
        return (int)s;
    }
    s = do_step(c, t, h, fmi2True);
    if (s > fmi2Warning) {
        *failed = 1;
        return (int)s;
    }
    s = get_real(c, vr_real, n_real, reals);
    if (s > fmi2Warning) {
        *failed = 2;
        return (int)s;
    }
    return (int)s;
}
