/*
 * The FMI 3.0 co-simulation functions of AirJet's exported FMUs over fmu_shell.h (read its header
 * comment for what a kind's file defines): instantiation (co-simulation only, no event mode), the state
 * machine, fmi3DoStep, the FMU states.  The kind's file defines the value functions it has; the other
 * FMI 3.0 functions are generated stubs that log and fail (airjet3_unsupported).
 */
#ifndef AIRJET_FMI3_SHELL_H
#define AIRJET_FMI3_SHELL_H

#include "fmi3Functions.h"

#include <stdlib.h>

#define SHELL_LOGS_ERRORS_WHEN_OFF 0 /* FMI 3.0, 2.3.1: with loggingOn false nothing is logged */
#define SHELL_CALLBACKS                                                                                             \
    fmi3InstanceEnvironment env;                                                                                    \
    fmi3LogMessageCallback logger;                                                                                  \
    fmi3Float64 time; /* the independent variable: the start, then where the last step ended */
#include "fmu_shell.h"

/* FMI 3.0's independent variable, as a kind's table names it */
#define SHELL_TIME VAR("time", V_FLOAT64, 0, time, 0, 0)

static void shell_log(Instance *c, int status, const char *message) {
    if (c->logger != NULL) c->logger(c->env, (fmi3Status)status, "logStatusError", message);
}

static void *shell_alloc(Instance *c, size_t bytes) { (void)c; return calloc(1, bytes); }
static void shell_free(Instance *c, void *p) { (void)c; free(p); }

fmi3Status airjet3_unsupported(fmi3Instance instance, const char *function);
fmi3Status airjet3_unsupported(fmi3Instance instance, const char *function) {
    Instance *c = checked(instance, function, ANY);
    if (c != NULL) {
        char msg[128];
        snprintf(msg, sizeof msg, "%s: not supported by this FMU", function);
        logf_(c, fmi3Error, msg);
    }
    return fmi3Error;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

static void refuse(fmi3InstanceEnvironment env, fmi3LogMessageCallback log, fmi3Boolean loggingOn,
                   const char *message) {
    if (log != NULL && loggingOn) log(env, fmi3Error, "logStatusError", message);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    refuse(instanceEnvironment, logMessage, loggingOn,
           "fmi3InstantiateModelExchange: this FMU supports co-simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    refuse(instanceEnvironment, logMessage, loggingOn,
           "fmi3InstantiateScheduledExecution: this FMU supports co-simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    Instance *c;
    (void)resourcePath, (void)visible, (void)earlyReturnAllowed, (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables, (void)intermediateUpdate;
    if (instantiationToken == NULL || strcmp(instantiationToken, KIND_GUID) != 0 || eventModeUsed) {
        refuse(instanceEnvironment, logMessage, loggingOn,
               "fmi3InstantiateCoSimulation: expected instantiation token " KIND_GUID " and no event mode");
        return NULL;
    }
    c = (Instance *)calloc(1, sizeof(Instance));
    if (c == NULL) return NULL;
    if (aj_registry_add(AJ_REG_INSTANCE, c) != 0) {
        free(c);
        return NULL;
    }
    c->magic = KIND_MAGIC;
    c->env = instanceEnvironment;
    c->logger = logMessage;
    if (instanceName != NULL) strncpy(c->name, instanceName, sizeof c->name - 1);
    c->logging = loggingOn ? 1 : 0;
    c->state = S_INSTANTIATED;
    if (instance_fresh(c) != 0) {
        aj_registry_remove(AJ_REG_INSTANCE, c);
        free(c);
        return NULL;
    }
    return c;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *c = checked(instance, "fmi3FreeInstance", ANY);
    if (c != NULL) {
        aj_registry_remove(AJ_REG_INSTANCE, c);
        c->magic = 0;
        free(c);
    }
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    Instance *c = checked(instance, "fmi3SetDebugLogging", ANY);
    if (c == NULL || (nCategories > 0 && categories == NULL)) return fmi3Error;
    c->logging = loggingOn ? 1 : 0;
    return fmi3OK;
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Instance *c = checked(instance, "fmi3EnterInitializationMode", BEFORE_INIT);
    (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
    if (c == NULL) return fmi3Error;
    if (!isfinite(startTime)) {
        logf_(c, fmi3Error, "fmi3EnterInitializationMode: startTime must be finite");
        return fmi3Error;
    }
    c->time = c->t0 = startTime; /* the first sample instant */
    c->state = S_INITIALIZATION;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Instance *c = checked(instance, "fmi3ExitInitializationMode", BIT(S_INITIALIZATION));
    return c == NULL ? fmi3Error : (fmi3Status)shell_exit_initialization(c);
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    Instance *c = checked(instance, "fmi3Terminate", BIT(S_STEPPING) | BIT(S_ERROR));
    return c == NULL ? fmi3Error : (fmi3Status)shell_terminate(c);
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    Instance *c = checked(instance, "fmi3Reset", ANY);
    if (c == NULL) return fmi3Error;
    c->time = 0.0;
    return (fmi3Status)shell_reset(c);
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    Instance *c = checked(instance, "fmi3DoStep", BIT(S_STEPPING));
    int status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (c == NULL) return fmi3Error;
    if (eventHandlingNeeded == NULL || terminateSimulation == NULL || earlyReturn == NULL ||
        lastSuccessfulTime == NULL) {
        logf_(c, fmi3Error, "fmi3DoStep: NULL output arguments");
        return fmi3Error;
    }
    status = shell_step(c, currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = status == SHELL_OK ? currentCommunicationPoint + communicationStepSize
                                              : currentCommunicationPoint;
    if (status == SHELL_OK) c->time = *lastSuccessfulTime;
    return (fmi3Status)status;
}

/* -- values: the kind's table (kind_vars), then the independent time ---------------------------------------- */

/* The variable of FMI 3.0 reference vr (its index in the table), or NULL. */
static const ShellVar *var_of_ref3(unsigned vr) {
    size_t n;
    const ShellVar *vars = kind_vars(&n);
    return vr < n ? &vars[vr] : NULL;
}

static ShellValue value_in3(unsigned type, const void *values, size_t k) {
    ShellValue x;
    if (type == V_FLOAT64) x.f = ((const fmi3Float64 *)values)[k];
    else if (type == V_STRING) x.s = ((const fmi3String *)values)[k];
    else if (type == V_BOOLEAN) x.i = ((const fmi3Boolean *)values)[k] ? 1 : 0;
    else if (type == V_INT8) x.i = ((const fmi3Int8 *)values)[k];
    else x.i = ((const fmi3Int32 *)values)[k];
    return x;
}

static void value_out3(unsigned type, void *values, size_t k, ShellValue x) {
    if (type == V_FLOAT64) ((fmi3Float64 *)values)[k] = x.f;
    else if (type == V_STRING) ((fmi3String *)values)[k] = x.s;
    else if (type == V_BOOLEAN) ((fmi3Boolean *)values)[k] = x.i ? fmi3True : fmi3False;
    else if (type == V_INT8) ((fmi3Int8 *)values)[k] = (fmi3Int8)x.i;
    else ((fmi3Int32 *)values)[k] = (fmi3Int32)x.i;
}

/* How many values the references hold (arrays count their elements), or 0 with a log message for a reference
 * that is no variable of `type` or a count that is not nValues. */
static size_t values_held(Instance *c, const char *fn, unsigned type, const fmi3ValueReference vr[], size_t nvr,
                          size_t nValues) {
    size_t i, total = 0;
    for (i = 0; i < nvr; ++i) {
        const ShellVar *v = var_of_ref3(vr[i]);
        if (v == NULL || v->type != type) {
            bad_vr(c, fn, vr[i]);
            return 0;
        }
        total += v->count;
    }
    if (total != nValues) {
        char msg[160];
        snprintf(msg, sizeof msg, "%s: nValues = %lu, the references hold %lu values", fn, (unsigned long)nValues,
                 (unsigned long)total);
        logf_(c, fmi3Error, msg);
        return 0;
    }
    return total;
}

/* Get (into `out`) or set (from `in`) variables of `type`: every reference and every value checked before the
 * first is set, so a refused call changes nothing. */
static fmi3Status values3(fmi3Instance instance, const char *fn, unsigned type, int set,
                          const fmi3ValueReference vr[], size_t nvr, const void *in, void *out, size_t nValues) {
    Instance *c = checked(instance, fn, set ? SETTABLE : ANY);
    size_t i, j, k;
    if (c == NULL || bad_refs(c, fn, vr, nvr, set ? in : out)) return fmi3Error;
    if (nvr == 0) return fmi3OK;
    if (values_held(c, fn, type, vr, nvr, nValues) == 0) return fmi3Error;
    for (i = 0, k = 0; set && i < nvr; ++i)
        for (j = 0; j < var_of_ref3(vr[i])->count; j++)
            if (var_refuses(c, fn, vr[i], var_of_ref3(vr[i]), value_in3(type, in, k++)) != SHELL_OK) return fmi3Error;
    for (i = 0, k = 0; i < nvr; ++i) {
        const ShellVar *v = var_of_ref3(vr[i]);
        for (j = 0; j < v->count; j++, k++) {
            if (set) var_put(c, v, j, value_in3(type, in, k));
            else value_out3(type, out, k, var_get(c, v, j));
        }
    }
    return fmi3OK;
}

#define VALUES3(Type, type)                                                                                        \
    fmi3Status fmi3Get##Type(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3##Type values[],       \
                             size_t nValues) {                                                                     \
        return values3(c, "fmi3Get" #Type, type, 0, vr, nvr, NULL, values, nValues);                               \
    }                                                                                                              \
    fmi3Status fmi3Set##Type(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3##Type values[], \
                             size_t nValues) {                                                                     \
        return values3(c, "fmi3Set" #Type, type, 1, vr, nvr, values, NULL, nValues);                               \
    }
VALUES3(Float64, V_FLOAT64)
VALUES3(Int32, V_INT32)
VALUES3(Int8, V_INT8)
VALUES3(Boolean, V_BOOLEAN)
VALUES3(String, V_STRING)

/* -- FMU states ---------------------------------------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *s) {
    Instance *c = checked(instance, "fmi3GetFMUState", ANY);
    return (c == NULL || s == NULL) ? fmi3Error : (fmi3Status)state_get(c, "fmi3GetFMUState", s);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState s) {
    Instance *c = checked(instance, "fmi3SetFMUState", ANY);
    return c == NULL ? fmi3Error : (fmi3Status)state_set(c, "fmi3SetFMUState", s);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *s) {
    Instance *c = checked(instance, "fmi3FreeFMUState", ANY);
    return (c == NULL || s == NULL) ? fmi3Error : (fmi3Status)state_free(c, "fmi3FreeFMUState", s);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState s, size_t *n) {
    Instance *c = checked(instance, "fmi3SerializedFMUStateSize", ANY);
    if (c == NULL || n == NULL || own_state(s) == NULL) return fmi3Error;
    *n = sizeof(Dynamic);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState s, fmi3Byte b[], size_t n) {
    Instance *c = checked(instance, "fmi3SerializeFMUState", ANY);
    return c == NULL ? fmi3Error : (fmi3Status)state_serialize(c, "fmi3SerializeFMUState", s, b, n);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte b[], size_t n, fmi3FMUState *s) {
    Instance *c = checked(instance, "fmi3DeserializeFMUState", ANY);
    return c == NULL ? fmi3Error : (fmi3Status)state_deserialize(c, "fmi3DeserializeFMUState", b, n, s);
}

#endif
