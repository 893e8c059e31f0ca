/*
 * The FMI 2.0 co-simulation functions of AirJet's exported FMUs over fmu_shell.h (read its header
 * comment for what a kind's file defines).  The memory comes from the importer's callbacks.
 */
#ifndef AIRJET_FMI2_SHELL_H
#define AIRJET_FMI2_SHELL_H

#include "fmi2Functions.h"

#define SHELL_LOGS_ERRORS_WHEN_OFF 1 /* FMI 2.0, 2.1.3: errors are not debug output */
#define SHELL_CALLBACKS fmi2CallbackFunctions cb;
#include "fmu_shell.h"

static void shell_log(Instance *c, int status, const char *message) {
    if (c->cb.logger != NULL)
        c->cb.logger(c->cb.componentEnvironment, c->name, (fmi2Status)status, "logStatusError", "%s", message);
}

static void *shell_alloc(Instance *c, size_t bytes) { return c->cb.allocateMemory(1, bytes); }
static void shell_free(Instance *c, void *p) { c->cb.freeMemory(p); }

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *c;
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) return NULL;
    if (fmuType != fmi2CoSimulation || fmuGUID == NULL || strcmp(fmuGUID, KIND_GUID) != 0) {
        if (functions->logger != NULL)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "?", fmi2Error,
                              "logStatusError", "fmi2Instantiate: expected fmi2CoSimulation and GUID %s", KIND_GUID);
        return NULL;
    }
    c = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (c == NULL) return NULL;
    if (aj_registry_add(AJ_REG_INSTANCE, c) != 0) {
        functions->freeMemory(c);
        return NULL;
    }
    memset(c, 0, sizeof *c);
    c->magic = KIND_MAGIC;
    c->cb = *functions;
    if (instanceName != NULL) strncpy(c->name, instanceName, sizeof c->name - 1);
    c->logging = loggingOn ? 1 : 0;
    c->state = S_INSTANTIATED;
    if (instance_fresh(c) != 0) {
        aj_registry_remove(AJ_REG_INSTANCE, c);
        functions->freeMemory(c);
        return NULL;
    }
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = checked(comp, "fmi2FreeInstance", ANY);
    if (c != NULL) {
        fmi2CallbackFreeMemory release = c->cb.freeMemory;
        aj_registry_remove(AJ_REG_INSTANCE, c);
        c->magic = 0;
        release(c);
    }
}

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *c = checked(comp, "fmi2SetDebugLogging", ANY);
    if (c == NULL || (nCategories > 0 && categories == NULL)) return fmi2Error;
    c->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *c = checked(comp, "fmi2SetupExperiment", BEFORE_INIT);
    (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
    if (c == NULL) return fmi2Error;
    if (!isfinite(startTime)) {
        logf_(c, fmi2Error, "fmi2SetupExperiment: startTime must be finite");
        return fmi2Error;
    }
    c->t0 = startTime; /* the first sample instant */
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Instance *c = checked(comp, "fmi2EnterInitializationMode", BEFORE_INIT);
    if (c == NULL) return fmi2Error;
    c->state = S_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = checked(comp, "fmi2ExitInitializationMode", BIT(S_INITIALIZATION));
    return c == NULL ? fmi2Error : (fmi2Status)shell_exit_initialization(c);
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    Instance *c = checked(comp, "fmi2Terminate", BIT(S_STEPPING) | BIT(S_ERROR));
    return c == NULL ? fmi2Error : (fmi2Status)shell_terminate(c);
}

fmi2Status fmi2Reset(fmi2Component comp) {
    Instance *c = checked(comp, "fmi2Reset", ANY);
    return c == NULL ? fmi2Error : (fmi2Status)shell_reset(c);
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *c = checked(comp, "fmi2DoStep", BIT(S_STEPPING));
    (void)noSetFMUStatePriorToCurrentPoint;
    return c == NULL ? fmi2Error : (fmi2Status)shell_step(c, currentCommunicationPoint, communicationStepSize);
}

/* The variable of FMI 2.0 reference vr (its element in *j), or NULL. */
static const ShellVar *var_of_ref2(unsigned vr, size_t *j) {
    size_t n, i, first = 0;
    const ShellVar *vars = kind_vars(&n);
    for (i = 0; i < n; first += vars[i].count, i++) {
        if (vr >= first && vr - first < vars[i].count) {
            *j = vr - first;
            return &vars[i];
        }
    }
    return NULL;
}

/* FMI 2.0's C type of a variable type: Real, Integer (Int32 and Int8), Boolean, String */
static unsigned class2(unsigned type) { return type == V_INT8 ? V_INT32 : type; }

static ShellValue value_in2(unsigned cls, const void *values, size_t i) {
    ShellValue x;
    if (cls == V_FLOAT64) x.f = ((const fmi2Real *)values)[i];
    else if (cls == V_STRING) x.s = ((const fmi2String *)values)[i];
    else if (cls == V_BOOLEAN) x.i = ((const fmi2Boolean *)values)[i] != fmi2False;
    else x.i = ((const fmi2Integer *)values)[i];
    return x;
}

static void value_out2(unsigned cls, void *values, size_t i, ShellValue x) {
    if (cls == V_FLOAT64) ((fmi2Real *)values)[i] = x.f;
    else if (cls == V_STRING) ((fmi2String *)values)[i] = x.s;
    else if (cls == V_BOOLEAN) ((fmi2Boolean *)values)[i] = x.i ? fmi2True : fmi2False;
    else ((fmi2Integer *)values)[i] = (fmi2Integer)x.i;
}

/* Get (into `out`) or set (from `in`) the variables of FMI 2.0 type cls: every reference and every value checked
 * before the first is set, so a refused call changes nothing. */
static fmi2Status values2(fmi2Component comp, const char *fn, unsigned cls, int set, const fmi2ValueReference vr[],
                          size_t nvr, const void *in, void *out) {
    Instance *c = checked(comp, fn, set ? SETTABLE : ANY);
    size_t i, j;
    if (c == NULL || bad_refs(c, fn, vr, nvr, set ? in : out)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        const ShellVar *v = var_of_ref2(vr[i], &j);
        if (v == NULL || class2(v->type) != cls) return (fmi2Status)bad_vr(c, fn, vr[i]);
        if (set && var_refuses(c, fn, vr[i], v, value_in2(cls, in, i)) != SHELL_OK) return fmi2Error;
    }
    for (i = 0; i < nvr; ++i) {
        const ShellVar *v = var_of_ref2(vr[i], &j);
        if (set) var_put(c, v, j, value_in2(cls, in, i));
        else value_out2(cls, out, i, var_get(c, v, j));
    }
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{ return values2(c, "fmi2GetReal", V_FLOAT64, 0, vr, nvr, NULL, value); }
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{ return values2(c, "fmi2GetInteger", V_INT32, 0, vr, nvr, NULL, value); }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{ return values2(c, "fmi2GetBoolean", V_BOOLEAN, 0, vr, nvr, NULL, value); }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{ return values2(c, "fmi2GetString", V_STRING, 0, vr, nvr, NULL, value); }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{ return values2(c, "fmi2SetReal", V_FLOAT64, 1, vr, nvr, value, NULL); }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{ return values2(c, "fmi2SetInteger", V_INT32, 1, vr, nvr, value, NULL); }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{ return values2(c, "fmi2SetBoolean", V_BOOLEAN, 1, vr, nvr, value, NULL); }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{ return values2(c, "fmi2SetString", V_STRING, 1, vr, nvr, value, NULL); }

/* -- FMU states ---------------------------------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *s) {
    Instance *c = checked(comp, "fmi2GetFMUstate", ANY);
    return (c == NULL || s == NULL) ? fmi2Error : (fmi2Status)state_get(c, "fmi2GetFMUstate", s);
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate s) {
    Instance *c = checked(comp, "fmi2SetFMUstate", ANY);
    return c == NULL ? fmi2Error : (fmi2Status)state_set(c, "fmi2SetFMUstate", s);
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *s) {
    Instance *c = checked(comp, "fmi2FreeFMUstate", ANY);
    return (c == NULL || s == NULL) ? fmi2Error : (fmi2Status)state_free(c, "fmi2FreeFMUstate", s);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate s, size_t *n) {
    Instance *c = checked(comp, "fmi2SerializedFMUstateSize", ANY);
    if (c == NULL || n == NULL || own_state(s) == NULL) return fmi2Error;
    *n = sizeof(Dynamic);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    Instance *c = checked(comp, "fmi2SerializeFMUstate", ANY);
    return c == NULL ? fmi2Error
                     : (fmi2Status)state_serialize(c, "fmi2SerializeFMUstate", s, (unsigned char *)b, n);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    Instance *c = checked(comp, "fmi2DeSerializeFMUstate", ANY);
    return c == NULL ? fmi2Error
                     : (fmi2Status)state_deserialize(c, "fmi2DeSerializeFMUstate", (const unsigned char *)b, n, s);
}

/* -- what these FMUs do not do ------------------------------------------------------------------ */

static fmi2Status unsupported(fmi2Component comp, const char *fn) {
    Instance *c = checked(comp, fn, ANY);
    if (c != NULL) {
        char msg[128];
        snprintf(msg, sizeof msg, "%s: not supported by this FMU", fn);
        logf_(c, fmi2Error, msg);
    }
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[])
{ (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz; return unsupported(c, "fmi2GetDirectionalDerivative"); }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{ (void)vr; (void)nvr; (void)order; (void)value; return unsupported(c, "fmi2SetRealInputDerivatives"); }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{ (void)vr; (void)nvr; (void)order; (void)value; return unsupported(c, "fmi2GetRealOutputDerivatives"); }
fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v)
{ (void)s; (void)v; return unsupported(c, "fmi2GetStatus"); }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v)
{ (void)s; (void)v; return unsupported(c, "fmi2GetRealStatus"); }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v)
{ (void)s; (void)v; return unsupported(c, "fmi2GetIntegerStatus"); }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v)
{ (void)s; (void)v; return unsupported(c, "fmi2GetBooleanStatus"); }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v)
{ (void)s; (void)v; return unsupported(c, "fmi2GetStringStatus"); }

#endif
