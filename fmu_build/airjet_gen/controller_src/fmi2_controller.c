/*
 * The FMI 2.0 co-simulation wrapper of an exported AirJet controller.
 *
 * Inputs are named after the plant FMU's outputs (x, y, theta, vx, vy, omega in SI, or
 * sensor[j]), outputs are valve[i], so the two FMUs connect name to name.  A sampled system:
 * its period is time, not a call.  At each sample instant t_k = t0 + k T (T the plant FMU's
 * period, t0 the experiment's start) that a step covers, it samples the inputs (as set at the
 * step's start) and holds the command it computes as the output until the next instant
 * (controller_core_span): in a master that exchanges values every period (Jacobi, as fmpy's
 * SSP runner and libcosim do), the plant applies over period k the command of the sample
 * taken at t_(k-1), one period of computation delay; a step cut off the grid changes nothing
 * until the next instant.  The first instant's inputs are not a sample (masters differ on
 * what they pass before the first exchange: zeros, start values), so the valves stay closed
 * over it.
 *
 * Every call checks its instance and its arguments; a bad call gets fmi2Error (or
 * fmi2Fatal where nothing can be trusted) and a log message, never a crash.
 */
#include "fmi2Functions.h"

#include "controller_core.h"
#include "registry.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#define N_REAL AIRJET_POLICY_N_REAL_INPUTS
#define N_BOOL AIRJET_POLICY_N_BOOLEAN_INPUTS
#define N_VALVES AIRJET_POLICY_N_NOZZLES
#define VR_VALVE0 ((fmi2ValueReference)(N_REAL + N_BOOL))

#define MAGIC 0x41434f4eu /* "ACON" */

typedef struct {
    unsigned magic;
    fmi2CallbackFunctions cb;
    char name[64];
    int logging;
    ControllerCore core;
} Instance;

static void logf_(Instance *c, fmi2Status status, const char *category, const char *message)
{
    if (c != NULL && c->cb.logger != NULL && (c->logging || status >= fmi2Warning)) {
        c->cb.logger(c->cb.componentEnvironment, c->name, status, category, "%s", message);
    }
}

static Instance *checked(fmi2Component comp, const char *fn, unsigned allowed)
{
    Instance *c = (Instance *)comp;
    if (!aj_registry_has(AJ_REG_INSTANCE, comp) || c->magic != MAGIC) { /* looked up before it is read */
        return NULL;
    }
    if (!(allowed & (STATE_BIT(c->core.state)))) {
        char msg[160];
        strcpy(msg, fn);
        strcat(msg, ": not allowed in state ");
        strcat(msg, controller_state_name(c->core.state));
        logf_(c, fmi2Error, "logStatusError", msg);
        return NULL;
    }
    return c;
}

#define ANY ALL_STATES
#define BEFORE_INIT STATE_BIT(S_INSTANTIATED)
#define SETTABLE (STATE_BIT(S_INSTANTIATED) | STATE_BIT(S_INITIALIZATION) | STATE_BIT(S_STEPPING))
#define GETTABLE ALL_STATES

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Instance *c;
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        return NULL;
    }
    if (fmuType != fmi2CoSimulation || fmuGUID == NULL || strcmp(fmuGUID, AIRJET_POLICY_GUID) != 0) {
        if (functions->logger != NULL) {
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "?", fmi2Error,
                              "logStatusError", "fmi2Instantiate: expected fmi2CoSimulation and GUID %s",
                              AIRJET_POLICY_GUID);
        }
        return NULL;
    }
    c = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (c == NULL) {
        return NULL;
    }
    if (aj_registry_add(AJ_REG_INSTANCE, c) != 0) {
        functions->freeMemory(c);
        return NULL;
    }
    memset(c, 0, sizeof *c);
    c->magic = MAGIC;
    c->cb = *functions;
    if (instanceName != NULL) {
        strncpy(c->name, instanceName, sizeof c->name - 1);
    }
    c->logging = loggingOn ? 1 : 0;
    c->core.state = S_INSTANTIATED;
    controller_core_clear(&c->core);
    return c;
}

void fmi2FreeInstance(fmi2Component comp)
{
    Instance *c = checked(comp, "fmi2FreeInstance", ANY);
    if (c != NULL) {
        fmi2CallbackFreeMemory release = c->cb.freeMemory;
        aj_registry_remove(AJ_REG_INSTANCE, c);
        c->magic = 0;
        release(c);
    }
}

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    Instance *c = checked(comp, "fmi2SetDebugLogging", ANY);
    (void)categories;
    if (c == NULL || (nCategories > 0 && categories == NULL)) {
        return fmi2Error;
    }
    c->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *c = checked(comp, "fmi2SetupExperiment", BEFORE_INIT);
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (c == NULL) return fmi2Error;
    if (!isfinite(startTime)) {
        logf_(c, fmi2Error, "logStatusError", "fmi2SetupExperiment: startTime must be finite");
        return fmi2Error;
    }
    c->core.t0 = startTime; /* the first sample instant */
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    Instance *c = checked(comp, "fmi2EnterInitializationMode", BEFORE_INIT);
    if (c == NULL) return fmi2Error;
    c->core.state = S_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    Instance *c = checked(comp, "fmi2ExitInitializationMode", 1u << S_INITIALIZATION);
    if (c == NULL) return fmi2Error;
    c->core.state = S_STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp)
{
    Instance *c = checked(comp, "fmi2Terminate", STATE_BIT(S_STEPPING) | STATE_BIT(S_ERROR));
    if (c == NULL) return fmi2Error;
    c->core.state = S_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp)
{
    Instance *c = checked(comp, "fmi2Reset", ANY);
    if (c == NULL) return fmi2Error;
    controller_core_clear(&c->core);
    c->core.state = S_INSTANTIATED;
    return fmi2OK;
}

static int bad_refs(Instance *c, const char *fn, const fmi2ValueReference vr[], size_t nvr, const void *values)
{
    if (nvr > 0 && (vr == NULL || values == NULL)) {
        char msg[128];
        strcpy(msg, fn);
        strcat(msg, ": NULL value references or values");
        logf_(c, fmi2Error, "logStatusError", msg);
        return 1;
    }
    return 0;
}

static void bad_vr(Instance *c, const char *fn)
{
    char msg[128];
    strcpy(msg, fn);
    strcat(msg, ": a value reference that is not a variable of this type");
    logf_(c, fmi2Error, "logStatusError", msg);
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Instance *c = checked(comp, "fmi2GetReal", GETTABLE);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2GetReal", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (!controller_in_range(vr[i], 0u, N_REAL)) { bad_vr(c, "fmi2GetReal"); return fmi2Error; }
        value[i] = c->core.real_in[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    Instance *c = checked(comp, "fmi2GetInteger", GETTABLE);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2GetInteger", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (!controller_in_range(vr[i], VR_VALVE0, N_VALVES)) {
            bad_vr(c, "fmi2GetInteger");
            return fmi2Error;
        }
        value[i] = c->core.valves[vr[i] - VR_VALVE0];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    Instance *c = checked(comp, "fmi2GetBoolean", GETTABLE);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2GetBoolean", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (!controller_in_range(vr[i], N_REAL, N_BOOL)) {
            bad_vr(c, "fmi2GetBoolean");
            return fmi2Error;
        }
        value[i] = c->core.bool_in[vr[i] - N_REAL] ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    Instance *c = checked(comp, "fmi2GetString", GETTABLE);
    if (c == NULL || bad_refs(c, "fmi2GetString", vr, nvr, value)) return fmi2Error;
    if (nvr > 0) { bad_vr(c, "fmi2GetString"); return fmi2Error; }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Instance *c = checked(comp, "fmi2SetReal", SETTABLE);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2SetReal", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (!controller_in_range(vr[i], 0u, N_REAL)) { bad_vr(c, "fmi2SetReal"); return fmi2Error; }
    }
    for (i = 0; i < nvr; ++i) {
        c->core.real_in[vr[i]] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    Instance *c = checked(comp, "fmi2SetInteger", SETTABLE);
    if (c == NULL || bad_refs(c, "fmi2SetInteger", vr, nvr, value)) return fmi2Error;
    if (nvr > 0) { bad_vr(c, "fmi2SetInteger (the valves are outputs)"); return fmi2Error; }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    Instance *c = checked(comp, "fmi2SetBoolean", SETTABLE);
    size_t i;
    if (c == NULL || bad_refs(c, "fmi2SetBoolean", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        if (!controller_in_range(vr[i], N_REAL, N_BOOL)) {
            bad_vr(c, "fmi2SetBoolean");
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; ++i) {
        c->core.bool_in[vr[i] - N_REAL] = value[i] ? 1u : 0u;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    Instance *c = checked(comp, "fmi2SetString", SETTABLE);
    if (c == NULL || bad_refs(c, "fmi2SetString", vr, nvr, value)) return fmi2Error;
    if (nvr > 0) { bad_vr(c, "fmi2SetString"); return fmi2Error; }
    return fmi2OK;
}

static fmi2Status unsupported(fmi2Component comp, const char *fn)
{
    Instance *c = checked(comp, fn, ANY);
    if (c != NULL) {
        char msg[128];
        strcpy(msg, fn);
        strcat(msg, ": not supported by this FMU");
        logf_(c, fmi2Error, "logStatusError", msg);
    }
    return fmi2Error;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; return unsupported(c, "fmi2GetFMUstate"); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)s; return unsupported(c, "fmi2SetFMUstate"); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; return unsupported(c, "fmi2FreeFMUstate"); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n)
{ (void)s; (void)n; return unsupported(c, "fmi2SerializedFMUstateSize"); }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
{ (void)s; (void)b; (void)n; return unsupported(c, "fmi2SerializeFMUstate"); }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s)
{ (void)s; (void)b; (void)n; return unsupported(c, "fmi2DeSerializeFMUstate"); }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[])
{ (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz; return unsupported(c, "fmi2GetDirectionalDerivative"); }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{ (void)vr; (void)nvr; (void)order; (void)value; return unsupported(c, "fmi2SetRealInputDerivatives"); }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{ (void)vr; (void)nvr; (void)order; (void)value; return unsupported(c, "fmi2GetRealOutputDerivatives"); }

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *c = checked(comp, "fmi2DoStep", 1u << S_STEPPING);
    int status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (c == NULL) return fmi2Error;
    if (!(communicationStepSize > 0.0)) {
        logf_(c, fmi2Error, "logStatusError", "fmi2DoStep: communicationStepSize must be > 0");
        return fmi2Error;
    }
    status = controller_core_span(&c->core, currentCommunicationPoint, communicationStepSize);
    if (status == -2) {
        logf_(c, fmi2Error, "logStatusError", "fmi2DoStep: the step crosses more than 1000000 sample instants "
              "(or its time is not finite): step at most 1000000 periods at a time");
        return fmi2Error;
    }
    if (status != 0) {
        logf_(c, fmi2Error, "logStatusError", "fmi2DoStep: the controller refused its inputs");
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }

static fmi2Status no_status(fmi2Component comp, const char *fn)
{
    return unsupported(comp, fn);
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v)
{ (void)s; (void)v; return no_status(c, "fmi2GetStatus"); }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v)
{ (void)s; (void)v; return no_status(c, "fmi2GetRealStatus"); }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v)
{ (void)s; (void)v; return no_status(c, "fmi2GetIntegerStatus"); }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v)
{ (void)s; (void)v; return no_status(c, "fmi2GetBooleanStatus"); }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v)
{ (void)s; (void)v; return no_status(c, "fmi2GetStringStatus"); }
