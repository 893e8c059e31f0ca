/*
 * The FMI 3.0 co-simulation wrapper of an exported AirJet controller: the same controller,
 * the same timing and the same checks as fmi2_controller.c (read its header comment).
 *
 * The variables (generated into fmi3_controller_vars.h from the same tables as the model
 * description): the independent time, the inputs named after the plant FMU's outputs (x ...
 * omega, or the detectors as the array sensor[D] or as the scalars sensor_1 ...), and the
 * commands as the array valve[M] or as the scalars valve_1 ... .  The FMI 3.0 functions a
 * co-simulation controller has no use for are generated stubs that log and fail
 * (fmi3_controller_stubs.c).
 */
#include "fmi3Functions.h"

#include "controller_core.h"
#include "registry.h"

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

enum { V_TIME, V_REAL_IN, V_BOOL_IN, V_VALVE_OUT };
typedef struct {
    int kind;        /* V_TIME, V_REAL_IN (Float64), V_BOOL_IN (Boolean), V_VALVE_OUT (Int8) */
    unsigned first;  /* first element in the instance's array of that kind */
    unsigned count;  /* elements (1 for a scalar) */
} ControllerVar3;

#include "fmi3_controller_vars.h"

#define N_REAL AIRJET_POLICY_N_REAL_INPUTS
#define N_BOOL AIRJET_POLICY_N_BOOLEAN_INPUTS
#define N_VALVES AIRJET_POLICY_N_NOZZLES
#define MAGIC 0x41433330u /* "AC30" */

typedef struct {
    unsigned magic;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logger;
    char name[64];
    int logging;
    ControllerCore core;
} Instance;

/* FMI 3.0, 2.3.1: with logging off nothing is logged, errors included (the plant's FMI 3.0 rule); the status
 * codes report them */
static void log3(Instance *c, fmi3Status status, const char *category, const char *fn, const char *text)
{
    if (c != NULL && c->logger != NULL && c->logging) {
        char msg[200];
        strncpy(msg, fn, sizeof msg - 1);
        msg[sizeof msg - 1] = '\0';
        strncat(msg, ": ", sizeof msg - strlen(msg) - 1);
        strncat(msg, text, sizeof msg - strlen(msg) - 1);
        c->logger(c->env, status, category, msg);
    }
}

#define ANY ALL_STATES
#define BIT(s) STATE_BIT(s)

static Instance *checked(fmi3Instance inst, const char *fn, unsigned allowed)
{
    Instance *c = (Instance *)inst;
    if (!aj_registry_has(AJ_REG_INSTANCE, inst) || c->magic != MAGIC) { /* looked up before it is read */
        return NULL;
    }
    if (!(allowed & BIT(c->core.state))) {
        char text[96] = "not allowed in ";
        strncat(text, controller_state_name(c->core.state), sizeof text - strlen(text) - 1);
        log3(c, fmi3Error, "logStatusError", fn, text);
        return NULL;
    }
    return c;
}

fmi3Status airjet3_unsupported(fmi3Instance instance, const char *function);
fmi3Status airjet3_unsupported(fmi3Instance instance, const char *function)
{
    Instance *c = checked(instance, function, ANY);
    log3(c, fmi3Error, "logStatusError", function, "not supported by this FMU");
    return fmi3Error;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    if (logMessage != NULL && loggingOn) {
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: this FMU supports co-simulation only");
    }
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage != NULL && loggingOn) {
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU supports co-simulation only");
    }
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    Instance *c;
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    if (instantiationToken == NULL || strcmp(instantiationToken, AIRJET_POLICY3_TOKEN) != 0 || eventModeUsed) {
        if (logMessage != NULL && loggingOn) {
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: expected instantiation token " AIRJET_POLICY3_TOKEN
                       " and no event mode");
        }
        return NULL;
    }
    c = (Instance *)calloc(1, sizeof(Instance));
    if (c == NULL) {
        return NULL;
    }
    if (aj_registry_add(AJ_REG_INSTANCE, c) != 0) {
        free(c);
        return NULL;
    }
    c->magic = MAGIC;
    c->env = instanceEnvironment;
    c->logger = logMessage;
    if (instanceName != NULL) {
        strncpy(c->name, instanceName, sizeof c->name - 1);
    }
    c->logging = loggingOn ? 1 : 0;
    c->core.state = S_INSTANTIATED;
    controller_core_clear(&c->core);
    return c;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    Instance *c = checked(instance, "fmi3FreeInstance", ANY);
    if (c != NULL) {
        aj_registry_remove(AJ_REG_INSTANCE, c);
        c->magic = 0;
        free(c);
    }
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    Instance *c = checked(instance, "fmi3SetDebugLogging", ANY);
    if (c == NULL || (nCategories > 0 && categories == NULL)) return fmi3Error;
    c->logging = loggingOn ? 1 : 0;
    return fmi3OK;
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    Instance *c = checked(instance, "fmi3EnterInitializationMode", BIT(S_INSTANTIATED));
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (c == NULL) return fmi3Error;
    if (!isfinite(startTime)) {
        log3(c, fmi3Error, "logStatusError", "fmi3EnterInitializationMode", "startTime must be finite");
        return fmi3Error;
    }
    c->core.time = c->core.t0 = startTime; /* the first sample instant */
    c->core.state = S_INITIALIZATION;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    Instance *c = checked(instance, "fmi3ExitInitializationMode", BIT(S_INITIALIZATION));
    if (c == NULL) return fmi3Error;
    c->core.state = S_STEPPING;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    Instance *c = checked(instance, "fmi3Terminate", BIT(S_STEPPING) | BIT(S_ERROR));
    if (c == NULL) return fmi3Error;
    c->core.state = S_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    Instance *c = checked(instance, "fmi3Reset", ANY);
    if (c == NULL) return fmi3Error;
    controller_core_clear(&c->core);
    c->core.state = S_INSTANTIATED;
    return fmi3OK;
}

/* the variables of vr[] of one kind, and the number of values they hold (0: a bad reference) */
static size_t values_of(Instance *c, const char *fn, const fmi3ValueReference vr[], size_t nvr, int kind,
                        const void *values, size_t nValues)
{
    size_t i, total = 0;
    if (nvr > 0 && (vr == NULL || values == NULL)) {
        log3(c, fmi3Error, "logStatusError", fn, "NULL value references or values");
        return 0;
    }
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= AIRJET3_N_VARS || AIRJET3_VARS[vr[i]].kind != kind) {
            log3(c, fmi3Error, "logStatusError", fn, "a value reference that is not a variable of this type");
            return 0;
        }
        total += AIRJET3_VARS[vr[i]].count;
    }
    if (total != nValues) {
        log3(c, fmi3Error, "logStatusError", fn, "nValues is not the number of values of these variables");
        return 0;
    }
    return nvr == 0 ? 1 : total;
}

#define SETTABLE (BIT(S_INSTANTIATED) | BIT(S_INITIALIZATION) | BIT(S_STEPPING))
#define GETTABLE ANY

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues)
{
    Instance *c = checked(instance, "fmi3GetFloat64", GETTABLE);
    size_t i, k = 0, j;
    if (c == NULL) return fmi3Error;
    if (nvr > 0 && (vr == NULL || values == NULL)) {
        log3(c, fmi3Error, "logStatusError", "fmi3GetFloat64", "NULL value references or values");
        return fmi3Error;
    }
    for (i = 0; i < nvr; ++i) {
        const ControllerVar3 *v = vr[i] < AIRJET3_N_VARS ? &AIRJET3_VARS[vr[i]] : NULL;
        if (v == NULL || (v->kind != V_TIME && v->kind != V_REAL_IN) || k + v->count > nValues) {
            log3(c, fmi3Error, "logStatusError", "fmi3GetFloat64", "a value reference that is not a Float64 variable, "
                 "or more values than nValues");
            return fmi3Error;
        }
        for (j = 0; j < v->count; ++j) values[k++] = v->kind == V_TIME ? c->core.time : c->core.real_in[v->first + j];
    }
    if (k != nValues) {
        log3(c, fmi3Error, "logStatusError", "fmi3GetFloat64", "nValues is not the number of values of these variables");
        return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues)
{
    Instance *c = checked(instance, "fmi3SetFloat64", SETTABLE);
    size_t i, k = 0, j;
    if (c == NULL || values_of(c, "fmi3SetFloat64", vr, nvr, V_REAL_IN, values, nValues) == 0) return fmi3Error;
    for (i = 0; i < nvr; ++i) {
        for (j = 0; j < AIRJET3_VARS[vr[i]].count; ++j) c->core.real_in[AIRJET3_VARS[vr[i]].first + j] = values[k++];
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues)
{
    Instance *c = checked(instance, "fmi3GetBoolean", GETTABLE);
    size_t i, k = 0, j;
    if (c == NULL || values_of(c, "fmi3GetBoolean", vr, nvr, V_BOOL_IN, values, nValues) == 0) return fmi3Error;
    for (i = 0; i < nvr; ++i) {
        for (j = 0; j < AIRJET3_VARS[vr[i]].count; ++j) {
            values[k++] = c->core.bool_in[AIRJET3_VARS[vr[i]].first + j] ? fmi3True : fmi3False;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues)
{
    Instance *c = checked(instance, "fmi3SetBoolean", SETTABLE);
    size_t i, k = 0, j;
    if (c == NULL || values_of(c, "fmi3SetBoolean", vr, nvr, V_BOOL_IN, values, nValues) == 0) return fmi3Error;
    for (i = 0; i < nvr; ++i) {
        for (j = 0; j < AIRJET3_VARS[vr[i]].count; ++j) {
            c->core.bool_in[AIRJET3_VARS[vr[i]].first + j] = values[k++] ? 1u : 0u;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt8(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int8 values[],
                       size_t nValues)
{
    Instance *c = checked(instance, "fmi3GetInt8", GETTABLE);
    size_t i, k = 0, j;
    if (c == NULL || values_of(c, "fmi3GetInt8", vr, nvr, V_VALVE_OUT, values, nValues) == 0) return fmi3Error;
    for (i = 0; i < nvr; ++i) {
        for (j = 0; j < AIRJET3_VARS[vr[i]].count; ++j) values[k++] = c->core.valves[AIRJET3_VARS[vr[i]].first + j];
    }
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime)
{
    Instance *c = checked(instance, "fmi3DoStep", BIT(S_STEPPING));
    (void)noSetFMUStatePriorToCurrentPoint;
    if (c == NULL) return fmi3Error;
    if (!(communicationStepSize > 0.0) || eventHandlingNeeded == NULL || terminateSimulation == NULL
        || earlyReturn == NULL || lastSuccessfulTime == NULL) {
        log3(c, fmi3Error, "logStatusError", "fmi3DoStep", "communicationStepSize must be > 0, flags not NULL");
        return fmi3Error;
    }
    switch (controller_core_span(&c->core, currentCommunicationPoint, communicationStepSize)) {
    case 0: break;
    case -2:
        log3(c, fmi3Error, "logStatusError", "fmi3DoStep", "the step crosses more than 1000000 sample instants "
             "(or its time is not finite): step at most 1000000 periods at a time");
        return fmi3Error;
    default:
        log3(c, fmi3Error, "logStatusError", "fmi3DoStep", "the controller refused its inputs");
        return fmi3Error;
    }
    c->core.time = currentCommunicationPoint + communicationStepSize;
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = c->core.time;
    return fmi3OK;
}
