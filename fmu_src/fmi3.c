/* The thin FMI 3.0 layer over model.c, beside the FMI 2.0 one (fmi2.c): the state machines of FMI 3.0
 * (Model Exchange and Co-Simulation, no Event Mode in Co-Simulation), argument checks, logging through the
 * importer's logMessage, FMU state (de)serialisation, directional and adjoint derivatives.  Variables come from
 * the one table (variables.h) with the rows BASE[1..n] made FMI 3.0 arrays (variables3.c), or, built with
 * -DWM3_ARRAYS=0 (WallMo3s), every row a scalar of its FMI 2.0 name: the layout and the instantiation token are
 * all that differ (variables3.h).  Every rejected call
 * returns fmi3Error with a logged message and puts the instance into the error state, from which only
 * fmi3SetFMUState, fmi3Reset, fmi3FreeInstance and the getters (for diagnosis) lead on; nothing here aborts.
 * What FMI 2.0 does alike is the instance core, instance.c: this file has the FMI 3.0 signatures, argument
 * conventions, arrays and states. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "instance.h"
#include "model.h"
#include "variables.h"
#include "variables3.h"

/* The core's states with their FMI 3.0 names (Step Mode is the core's step state), and FMI 3.0's Terminated and
 * Error, numbered as they always were. */
typedef enum {
    Instantiated = WM_INSTANTIATED,
    InitializationMode = WM_INITIALIZATION_MODE,
    EventMode = WM_EVENT_MODE,
    ContinuousTimeMode = WM_CONTINUOUS_TIME_MODE,
    StepMode = WM_STEP_MODE,
    Terminated = WM_FIRST_LAYER_STATE << 0,
    Error = WM_FIRST_LAYER_STATE << 1,
} MachineState;

#define ANY_STATE (Instantiated | InitializationMode | EventMode | ContinuousTimeMode | StepMode | Terminated | Error)
#define READABLE (InitializationMode | EventMode | ContinuousTimeMode | StepMode | Terminated | Error)
#define ME_READABLE (InitializationMode | EventMode | ContinuousTimeMode | Terminated | Error)
/* Where a Float64 may be set; which row in which state is the core's wmi_settable (FMI 3.0: parameters before
 * initialisation ends, tunable ones in Event and Step Mode; inputs in every state the setter allows). */
#define SET_STATES (Instantiated | InitializationMode | EventMode | ContinuousTimeMode | StepMode)
/* In Continuous-Time Mode only continuous inputs may change; the FMU's Booleans are all outputs. */
#define DISCRETE_SET_STATES (Instantiated | InitializationMode | EventMode | StepMode)

/* The state machine in one table: every function that takes an instance, the machine states it may be called in
 * and the interface types that have it.  fmi3FreeInstance, allowed in every state, is the one function that
 * checks nothing. */
#define FMI3_CALLS(X)                                                                                       \
    X(fmi3SetDebugLogging, ANY_STATE, WM_BOTH)                                                              \
    X(fmi3EnterInitializationMode, Instantiated, WM_BOTH)                                                   \
    X(fmi3ExitInitializationMode, InitializationMode, WM_BOTH)                                              \
    /* Co-Simulation has no Event Mode here (hasEventMode=false) */                                         \
    X(fmi3EnterEventMode, ContinuousTimeMode, WM_ME)                                                        \
    X(fmi3Terminate, EventMode | ContinuousTimeMode | StepMode, WM_BOTH)                                    \
    X(fmi3Reset, ANY_STATE, WM_BOTH)                                                                        \
    X(fmi3GetFloat64, READABLE, WM_BOTH)                                                                    \
    X(fmi3GetBoolean, READABLE, WM_BOTH)                                                                    \
    X(fmi3SetFloat64, SET_STATES, WM_BOTH)                                                                  \
    X(fmi3SetBoolean, DISCRETE_SET_STATES, WM_BOTH)                                                         \
    /* the types of which the FMU has no variable */                                                        \
    X(fmi3GetFloat32, READABLE, WM_BOTH)                                                                    \
    X(fmi3SetFloat32, SET_STATES, WM_BOTH)                                                                  \
    X(fmi3GetInt8, READABLE, WM_BOTH)                                                                       \
    X(fmi3SetInt8, DISCRETE_SET_STATES, WM_BOTH)                                                            \
    X(fmi3GetUInt8, READABLE, WM_BOTH)                                                                      \
    X(fmi3SetUInt8, DISCRETE_SET_STATES, WM_BOTH)                                                           \
    X(fmi3GetInt16, READABLE, WM_BOTH)                                                                      \
    X(fmi3SetInt16, DISCRETE_SET_STATES, WM_BOTH)                                                           \
    X(fmi3GetUInt16, READABLE, WM_BOTH)                                                                     \
    X(fmi3SetUInt16, DISCRETE_SET_STATES, WM_BOTH)                                                          \
    X(fmi3GetInt32, READABLE, WM_BOTH)                                                                      \
    X(fmi3SetInt32, DISCRETE_SET_STATES, WM_BOTH)                                                           \
    X(fmi3GetUInt32, READABLE, WM_BOTH)                                                                     \
    X(fmi3SetUInt32, DISCRETE_SET_STATES, WM_BOTH)                                                          \
    X(fmi3GetInt64, READABLE, WM_BOTH)                                                                      \
    X(fmi3SetInt64, DISCRETE_SET_STATES, WM_BOTH)                                                           \
    X(fmi3GetUInt64, READABLE, WM_BOTH)                                                                     \
    X(fmi3SetUInt64, DISCRETE_SET_STATES, WM_BOTH)                                                          \
    X(fmi3GetString, READABLE, WM_BOTH)                                                                     \
    X(fmi3SetString, DISCRETE_SET_STATES, WM_BOTH)                                                          \
    X(fmi3GetBinary, READABLE, WM_BOTH)                                                                     \
    X(fmi3SetBinary, DISCRETE_SET_STATES, WM_BOTH)                                                          \
    /* clocks: the FMU has none, and says so in any state */                                                \
    X(fmi3GetClock, ANY_STATE, WM_BOTH)                                                                     \
    X(fmi3SetClock, ANY_STATE, WM_BOTH)                                                                     \
    X(fmi3GetIntervalDecimal, ANY_STATE, WM_BOTH)                                                           \
    X(fmi3GetIntervalFraction, ANY_STATE, WM_BOTH)                                                          \
    X(fmi3GetShiftDecimal, ANY_STATE, WM_BOTH)                                                              \
    X(fmi3GetShiftFraction, ANY_STATE, WM_BOTH)                                                             \
    X(fmi3SetIntervalDecimal, ANY_STATE, WM_BOTH)                                                           \
    X(fmi3SetIntervalFraction, ANY_STATE, WM_BOTH)                                                          \
    X(fmi3SetShiftDecimal, ANY_STATE, WM_BOTH)                                                              \
    X(fmi3SetShiftFraction, ANY_STATE, WM_BOTH)                                                             \
    /* no clocks to evaluate; Configuration Mode is for structural parameters, which the FMU has not */     \
    X(fmi3EvaluateDiscreteStates, 0, WM_BOTH)                                                               \
    X(fmi3EnterConfigurationMode, 0, WM_BOTH)                                                               \
    X(fmi3ExitConfigurationMode, 0, WM_BOTH)                                                                \
    X(fmi3GetNumberOfVariableDependencies, ANY_STATE, WM_BOTH)                                              \
    X(fmi3GetVariableDependencies, ANY_STATE, WM_BOTH)                                                      \
    X(fmi3GetFMUState, ANY_STATE, WM_BOTH)                                                                  \
    X(fmi3SetFMUState, ANY_STATE, WM_BOTH)                                                                  \
    X(fmi3FreeFMUState, ANY_STATE, WM_BOTH)                                                                 \
    X(fmi3SerializedFMUStateSize, ANY_STATE, WM_BOTH)                                                       \
    X(fmi3SerializeFMUState, ANY_STATE, WM_BOTH)                                                            \
    X(fmi3DeserializeFMUState, ANY_STATE, WM_BOTH)                                                          \
    X(fmi3GetDirectionalDerivative, READABLE, WM_BOTH)                                                      \
    X(fmi3GetAdjointDerivative, READABLE, WM_BOTH)                                                          \
    /* Model Exchange (Event Mode is Model Exchange's alone here) */                                        \
    X(fmi3UpdateDiscreteStates, EventMode, WM_BOTH)                                                         \
    X(fmi3EnterContinuousTimeMode, EventMode, WM_ME)                                                        \
    X(fmi3CompletedIntegratorStep, ContinuousTimeMode, WM_ME)                                               \
    X(fmi3SetTime, ContinuousTimeMode, WM_ME)                                                               \
    X(fmi3SetContinuousStates, ContinuousTimeMode, WM_ME)                                                   \
    X(fmi3GetContinuousStateDerivatives, ME_READABLE, WM_ME)                                                \
    X(fmi3GetEventIndicators, ME_READABLE, WM_ME)                                                           \
    X(fmi3GetContinuousStates, ME_READABLE, WM_ME)                                                          \
    X(fmi3GetNominalsOfContinuousStates, Instantiated | ME_READABLE, WM_ME)                                 \
    X(fmi3GetNumberOfEventIndicators, ANY_STATE, WM_ME)                                                     \
    X(fmi3GetNumberOfContinuousStates, ANY_STATE, WM_ME)                                                    \
    /* Co-Simulation: Step Mode is entered only from Event Mode, which Co-Simulation never enters here */   \
    X(fmi3EnterStepMode, 0, WM_CS)                                                                          \
    X(fmi3GetOutputDerivatives, StepMode | Terminated | Error, WM_CS)                                       \
    X(fmi3DoStep, StepMode, WM_CS)                                                                          \
    /* Scheduled Execution: not supported */                                                                \
    X(fmi3ActivateModelPartition, 0, 0)

enum { FMI3_CALLS(WM_CALL_ID) N_CALLS };
static const WmCallRule calls[N_CALLS] = {FMI3_CALLS(WM_CALL_RULE)};

/* The core logs with its own statuses; they must mean the same as FMI 3.0's (a negative array size if not). */
typedef char status_values_match[(WM_OK == (int)fmi3OK && WM_WARNING == (int)fmi3Warning &&
                                  WM_ERROR == (int)fmi3Error) ? 1 : -1];

/* The importer's logMessage and the environment it is called with. */
typedef struct {
    fmi3LogMessageCallback logger;
    fmi3InstanceEnvironment env;
} Logger;

/* The core first, so that a pointer to it is a pointer to the Instance (and the fmi3Instance). */
typedef struct {
    WmInstance core;
    Logger log;
    Wm3Layout layout;
} Instance;

static const Wm3Layout *layout_of(WmInstance *c) { return &((Instance *)c)->layout; }

/* The names of the states the core does not name (wmi_state_name). */
static const char *state_name(unsigned s) {
    switch (s) {
        case StepMode: return "Step Mode";
        case Terminated: return "Terminated";
        case Error: return "Error";
    }
    return "unknown";
}

/* FMI 3.0's logMessage takes the message as it is (no printf format, so nothing to escape) and no instance name,
 * so the name goes in front of the message.  context is a Logger. */
static void log_message(const void *context, const char *name, WmStatus status, const char *category,
                        const char *msg) {
    const Logger *l = (const Logger *)context;
    if (!l->logger) return;
    char full[1280];
    if (name)
        snprintf(full, sizeof full, "[%.200s] %s", name, msg);
    else
        snprintf(full, sizeof full, "%s", msg);
    l->logger(l->env, (fmi3Status)status, category, full);
}

/* FMI 3.0 has no memory callbacks: FMU states come from the C heap. */
static void *allocate(WmInstance *c, size_t size) {
    (void)c;
    return malloc(size);
}
static void release(WmInstance *c, void *p) {
    (void)c;
    free(p);
}

static const WmLayer fmi3_layer = {
    log_message,
    state_name,
    Error,
    {0, /* Model Exchange */ Instantiated | InitializationMode | EventMode | ContinuousTimeMode | Terminated | Error,
     /* Co-Simulation */ Instantiated | InitializationMode | StepMode | Terminated | Error, 0},
    0x574d5333u,                   /* "WMS3" */
    14695981039346656037ULL ^ 3u, /* not FMI 2.0's: its states are no FMU states of this layer */
    allocate,
    release,
};

/* The entry of every function that takes an instance: its row of the state machine. */
#define BEGIN(function)                          \
    WmInstance *c = (WmInstance *)instance;      \
    if (!c) return fmi3Error;                    \
    if (!wmi_allowed(c, &calls[F_##function])) return fmi3Error

#define REQUIRE(cond, ...) \
    if (!(cond)) return (wmi_fail(c, __VA_ARGS__), fmi3Error)

/* Fail the call: log, enter the error state and return fmi3Error. */
#define FAIL(...) (wmi_fail(c, __VA_ARGS__), fmi3Error)

/* A core step's outcome as the FMI 3.0 status. */
#define STATUS(ok) ((ok) ? fmi3OK : fmi3Error)

/* Log through the importer's logMessage when there is no instance (yet). */
#define LOG_WITHOUT_INSTANCE(logger, env, status, ...)                                 \
    do {                                                                              \
        const Logger without_instance = {logger, env};                                \
        wmi_log_without_instance(&fmi3_layer, &without_instance, NULL, status, __VA_ARGS__); \
    } while (0)

/* ---------------------------------------------------------------- inquire version, instantiate, free */

const char *fmi3GetVersion(void) { return fmi3Version; }

static Instance *instantiate(int type, const char *function, fmi3String instanceName, fmi3String instantiationToken,
                             fmi3String resourcePath, fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                             fmi3LogMessageCallback logger) {
#define REJECT(...)                                                 \
    do {                                                            \
        LOG_WITHOUT_INSTANCE(logger, env, WM_ERROR, __VA_ARGS__); \
        return NULL;                                                \
    } while (0)
    if (!wmi_has_visible_character(instanceName))
        REJECT("%s: instanceName must be non-empty, with a character that is not white space", function);
    char token[WM_GUID_SIZE];
    wm3_token(WM3_ARRAYS, token);
    if (!instantiationToken || strcmp(instantiationToken, token) != 0)
        REJECT("%s: instantiationToken '%s' does not match this FMU's '%s'",
               function, instantiationToken ? instantiationToken : "(null)", token);
#undef REJECT
    /* The FMU has no resources, so resourcePath is never read and need not exist (importers pass the path of a
     * resources folder the FMU does not have); one that is not an absolute path with a trailing separator, as
     * FMI 3.0 (2.3.1) asks, is only worth a warning. */
    if (resourcePath) {
        const size_t n = strlen(resourcePath);
#if defined(_WIN32)
        const bool absolute = n >= 3 && resourcePath[1] == ':';
        const bool trailing = n > 0 && (resourcePath[n - 1] == '\\' || resourcePath[n - 1] == '/');
#else
        const bool absolute = n > 0 && resourcePath[0] == '/';
        const bool trailing = n > 0 && resourcePath[n - 1] == '/';
#endif
        if (!absolute || !trailing)
            LOG_WITHOUT_INSTANCE(logger, env, WM_WARNING,
                                 "%s: resourcePath '%.200s' is not an absolute path with a trailing separator; the FMU "
                                 "has no resources and ignores it",
                                 function, resourcePath);
    }
    Instance *instance = (Instance *)calloc(1, sizeof(Instance));
    const size_t len = strlen(instanceName);
    char *name = instance ? (char *)malloc(len + 1) : NULL;
    if (!name) {
        free(instance);
        LOG_WITHOUT_INSTANCE(logger, env, WM_ERROR, "%s: out of memory", function);
        return NULL;
    }
    memcpy(name, instanceName, len + 1);
    instance->log.logger = logger;
    instance->log.env = env;
    wmi_init(&instance->core, &fmi3_layer, &instance->log, name, type, loggingOn);
    wm3_layout(&instance->layout, WM3_ARRAYS);
    return instance;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)visible;
    return instantiate(WM_ME, "fmi3InstantiateModelExchange", instanceName, instantiationToken, resourcePath, loggingOn,
                       instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)visible;
    (void)earlyReturnAllowed; /* the FMU never returns early */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    if (eventModeUsed) {
        LOG_WITHOUT_INSTANCE(logMessage, instanceEnvironment, WM_ERROR,
                             "fmi3InstantiateCoSimulation: eventModeUsed = true, but the FMU has no Event Mode in "
                             "Co-Simulation (hasEventMode=false)");
        return NULL;
    }
    if (nRequiredIntermediateVariables != 0) {
        LOG_WITHOUT_INSTANCE(logMessage, instanceEnvironment, WM_ERROR,
                             "fmi3InstantiateCoSimulation: %zu intermediate variables required, but the FMU provides "
                             "no intermediate update (providesIntermediateUpdate=false)",
                             nRequiredIntermediateVariables);
        return NULL;
    }
    return instantiate(WM_CS, "fmi3InstantiateCoSimulation", instanceName, instantiationToken, resourcePath, loggingOn,
                       instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    LOG_WITHOUT_INSTANCE(logMessage, instanceEnvironment, WM_ERROR,
                         "fmi3InstantiateScheduledExecution: the FMU does not support Scheduled Execution");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *c = (Instance *)instance;
    if (!c) return;
    wmi_log(&c->core, WM_LOG_CALLS, WM_OK, "fmi3FreeInstance");
    wmi_free_all_states(&c->core);
    free(c->core.name);
    free(c);
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    BEGIN(fmi3SetDebugLogging);
    /* 100: a rejected name is quoted no longer than FMI 3.0's message always quoted it. */
    return STATUS(wmi_set_debug_logging(c, "fmi3SetDebugLogging", loggingOn, nCategories, categories, 100));
}

/* ---------------------------------------------------------------- initialisation, termination, reset */

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    BEGIN(fmi3EnterInitializationMode);
    if (!wmi_check_experiment(c, "fmi3EnterInitializationMode", toleranceDefined, tolerance, startTime,
                              stopTimeDefined, stopTime))
        return fmi3Error;
    if (!wmi_check_parameters(c, "fmi3EnterInitializationMode")) return fmi3Error;
    wmi_set_experiment(c, startTime, stopTimeDefined, stopTime);
    c->state = InitializationMode;
    c->initial_stale = true;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    BEGIN(fmi3ExitInitializationMode);
    if (!wmi_exit_initialization(c, "fmi3ExitInitializationMode")) return fmi3Error;
    c->state = c->type == WM_ME ? EventMode : StepMode;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    BEGIN(fmi3EnterEventMode);
    c->state = EventMode;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    BEGIN(fmi3Terminate);
    c->state = Terminated;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    BEGIN(fmi3Reset);
    wmi_reset(c);
    /* FMI 3.0's reset has always also forgotten the stop time's value, which FMU states hold. */
    c->stop_time = 0.0;
    return fmi3OK;
}

/* ---------------------------------------------------------------- getting and setting values */

/* The FMI 3.0 variable of vr with its row range; false (and the error state) if vr is none of type `real`. */
static bool resolve(WmInstance *c, const char *function, fmi3ValueReference vr, bool real, unsigned *first,
                    unsigned *count) {
    const int v = wm3_variable_of(layout_of(c), vr);
    if (v < 0 || (vr < WM_N_REALS) != real) {
        wmi_fail(c, "%s: %u is not the value reference of a%s variable", function, (unsigned)vr,
             real ? " Float64" : " Boolean");
        return false;
    }
    *first = layout_of(c)->var[v].first;
    *count = layout_of(c)->var[v].count;
    return true;
}

/* The number of values that the value references stand for; false if one is unknown or nValues is wrong. */
static bool count_values(WmInstance *c, const char *function, const fmi3ValueReference vr[], size_t nvr, bool real,
                         size_t nValues, bool allow_event_indicators) {
    size_t n = 0;
    for (size_t i = 0; i < nvr; i++) {
        unsigned first = 0, count = 0;
        if (allow_event_indicators && wm3_event_indicators_of(layout_of(c), vr[i], &first, &count)) {
            n += count;
            continue;
        }
        if (!resolve(c, function, vr[i], real, &first, &count)) return false;
        n += count;
    }
    if (n != nValues) {
        wmi_fail(c, "%s: the value references stand for %zu values, not nValues = %zu", function, n, nValues);
        return false;
    }
    return true;
}

#define CHECK_ARRAYS(function, nvr, values, nValues)                                                           \
    REQUIRE(((nvr) == 0 || vr) && ((nValues) == 0 || (values)), "%s: valueReferences or values is NULL (nvr = %zu)", \
            function, (nvr))

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    BEGIN(fmi3GetFloat64);
    CHECK_ARRAYS("fmi3GetFloat64", nvr, values, nValues);
    if (!count_values(c, "fmi3GetFloat64", vr, nvr, true, nValues, true)) return fmi3Error;
    wmi_refresh(c);
    size_t j = 0;
    for (size_t i = 0; i < nvr; i++) {
        unsigned first = 0, count = 0;
        if (wm3_event_indicators_of(layout_of(c), vr[i], &first, &count)) {
            double z[WM_NZ];
            wm_event_indicators(&c->model, z);
            memcpy(values + j, z + first, count * sizeof z[0]);
            j += count;
            continue;
        }
        resolve(c, "fmi3GetFloat64", vr[i], true, &first, &count);
        for (unsigned k = 0; k < count; k++, j++) {
            values[j] = *wmi_real_ptr(&c->model, first + k);
            if (!wmi_finite_result(c, "fmi3GetFloat64", wm_name_of[first + k], values[j])) return fmi3Error;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues) {
    BEGIN(fmi3GetBoolean);
    CHECK_ARRAYS("fmi3GetBoolean", nvr, values, nValues);
    if (!count_values(c, "fmi3GetBoolean", vr, nvr, false, nValues, false)) return fmi3Error;
    wmi_refresh(c);
    size_t j = 0;
    for (size_t i = 0; i < nvr; i++) {
        unsigned first = 0, count = 0;
        resolve(c, "fmi3GetBoolean", vr[i], false, &first, &count);
        for (unsigned k = 0; k < count; k++) values[j++] = *wmi_boolean_ptr(&c->model, first + k);
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    BEGIN(fmi3SetFloat64);
    CHECK_ARRAYS("fmi3SetFloat64", nvr, values, nValues);
    if (!count_values(c, "fmi3SetFloat64", vr, nvr, true, nValues, false)) return fmi3Error;
    /* Check every value first so that a rejected call changes nothing. */
    bool parameter_set = false;
    size_t j = 0;
    for (size_t i = 0; i < nvr; i++) {
        unsigned first = 0, count = 0;
        resolve(c, "fmi3SetFloat64", vr[i], true, &first, &count);
        for (unsigned k = 0; k < count; k++, j++) {
            if (!wmi_settable(c, "fmi3SetFloat64", first + k)) return fmi3Error;
            REQUIRE(isfinite(values[j]), "fmi3SetFloat64: %s = %g is not a finite number", wm_name_of[first + k],
                    values[j]);
            parameter_set |= wm_causality_of[first + k] == C_parameter;
        }
    }
    j = 0;
    for (size_t i = 0; i < nvr; i++) {
        unsigned first = 0, count = 0;
        resolve(c, "fmi3SetFloat64", vr[i], true, &first, &count);
        for (unsigned k = 0; k < count; k++) *wmi_real_ptr(&c->model, first + k) = values[j++];
    }
    return STATUS(wmi_reals_set(c, "fmi3SetFloat64", parameter_set));
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues) {
    BEGIN(fmi3SetBoolean);
    CHECK_ARRAYS("fmi3SetBoolean", nvr, values, nValues);
    if (!count_values(c, "fmi3SetBoolean", vr, nvr, false, nValues, false)) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) {
        unsigned first = 0, count = 0;
        resolve(c, "fmi3SetBoolean", vr[i], false, &first, &count);
        for (unsigned k = 0; k < count; k++)
            if (!wmi_settable(c, "fmi3SetBoolean", first + k)) return fmi3Error;
    }
    return fmi3OK;
}

/* The types of which the FMU has no variable: any value reference is unknown. */
#define NO_VARIABLES_OF_TYPE(TYPE)                                                                                \
    fmi3Status fmi3Get##TYPE(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3##TYPE values[], \
                             size_t nValues) {                                                                    \
        BEGIN(fmi3Get##TYPE);                                                                                     \
        CHECK_ARRAYS("fmi3Get" #TYPE, nvr, values, nValues);                                                      \
        REQUIRE(nvr == 0, "fmi3Get" #TYPE ": %u is not the value reference of a " #TYPE " (the FMU has none)",    \
                (unsigned)vr[0]);                                                                                 \
        REQUIRE(nValues == 0, "fmi3Get" #TYPE ": nValues = %zu with no value references", nValues);              \
        return fmi3OK;                                                                                            \
    }                                                                                                             \
    fmi3Status fmi3Set##TYPE(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,                    \
                             const fmi3##TYPE values[], size_t nValues) {                                         \
        BEGIN(fmi3Set##TYPE);                                                                                     \
        CHECK_ARRAYS("fmi3Set" #TYPE, nvr, values, nValues);                                                      \
        REQUIRE(nvr == 0, "fmi3Set" #TYPE ": %u is not the value reference of a " #TYPE " (the FMU has none)",    \
                (unsigned)vr[0]);                                                                                 \
        REQUIRE(nValues == 0, "fmi3Set" #TYPE ": nValues = %zu with no value references", nValues);              \
        return fmi3OK;                                                                                            \
    }

NO_VARIABLES_OF_TYPE(Float32)
NO_VARIABLES_OF_TYPE(Int8)
NO_VARIABLES_OF_TYPE(UInt8)
NO_VARIABLES_OF_TYPE(Int16)
NO_VARIABLES_OF_TYPE(UInt16)
NO_VARIABLES_OF_TYPE(Int32)
NO_VARIABLES_OF_TYPE(UInt32)
NO_VARIABLES_OF_TYPE(Int64)
NO_VARIABLES_OF_TYPE(UInt64)
NO_VARIABLES_OF_TYPE(String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    BEGIN(fmi3GetBinary);
    REQUIRE((nvr == 0 || vr) && (nValues == 0 || (values && valueSizes)), "fmi3GetBinary: an array is NULL");
    REQUIRE(nvr == 0, "fmi3GetBinary: %u is not the value reference of a Binary (the FMU has none)",
            (unsigned)vr[0]);
    return fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    BEGIN(fmi3SetBinary);
    REQUIRE((nvr == 0 || vr) && (nValues == 0 || (values && valueSizes)), "fmi3SetBinary: an array is NULL");
    REQUIRE(nvr == 0, "fmi3SetBinary: %u is not the value reference of a Binary (the FMU has none)",
            (unsigned)vr[0]);
    return fmi3OK;
}

/* ---------------------------------------------------------------- clocks and structural parameters: none */

/* NAME without its fmi3, as NO_VARIABLES_OF_TYPE takes its type: the name is only ever pasted and quoted, never
 * expanded through the header's fmi3FullName. */
#define NO_CLOCKS(NAME)                                                              \
    BEGIN(fmi3##NAME);                                                               \
    return FAIL("fmi3" #NAME ": the FMU has no clocks (value reference %u)",         \
                nvr > 0 && vr ? (unsigned)vr[0] : 0u)

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)values;
    NO_CLOCKS(GetClock);
}
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)values;
    NO_CLOCKS(SetClock);
}
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)intervals;
    (void)qualifiers;
    NO_CLOCKS(GetIntervalDecimal);
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    NO_CLOCKS(GetIntervalFraction);
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[]) {
    (void)shifts;
    NO_CLOCKS(GetShiftDecimal);
}
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)counters;
    (void)resolutions;
    NO_CLOCKS(GetShiftFraction);
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)intervals;
    NO_CLOCKS(SetIntervalDecimal);
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)counters;
    (void)resolutions;
    NO_CLOCKS(SetIntervalFraction);
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)shifts;
    NO_CLOCKS(SetShiftDecimal);
}
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)counters;
    (void)resolutions;
    NO_CLOCKS(SetShiftFraction);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    BEGIN(fmi3EvaluateDiscreteStates);
    return fmi3OK;
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    BEGIN(fmi3EnterConfigurationMode);
    return fmi3OK;
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    BEGIN(fmi3ExitConfigurationMode);
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)nDependencies;
    BEGIN(fmi3GetNumberOfVariableDependencies);
    return FAIL("fmi3GetNumberOfVariableDependencies: not provided (providesPerElementDependencies=false; "
                   "value reference %u)", (unsigned)valueReference);
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    BEGIN(fmi3GetVariableDependencies);
    return FAIL("fmi3GetVariableDependencies: not provided (providesPerElementDependencies=false; value "
                   "reference %u)", (unsigned)dependent);
}

/* ---------------------------------------------------------------- FMU state
 * The format, its checks and the restore are the core's (instance.c); here are FMI 3.0's arguments. */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    BEGIN(fmi3GetFMUState);
    REQUIRE(FMUState, "fmi3GetFMUState: FMUState is NULL");
    return STATUS(wmi_get_state(c, "fmi3GetFMUState", FMUState));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    BEGIN(fmi3SetFMUState);
    REQUIRE(FMUState, "fmi3SetFMUState: FMUState is NULL");
    return STATUS(wmi_set_state(c, "fmi3SetFMUState", FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    BEGIN(fmi3FreeFMUState);
    wmi_free_state(c, FMUState);
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    BEGIN(fmi3SerializedFMUStateSize);
    REQUIRE(FMUState && size, "fmi3SerializedFMUStateSize: FMUState or size is NULL");
    *size = wmi_state_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    BEGIN(fmi3SerializeFMUState);
    REQUIRE(FMUState && serializedState, "fmi3SerializeFMUState: FMUState or serializedState is NULL");
    return STATUS(wmi_serialize_state(c, "fmi3SerializeFMUState", FMUState, serializedState, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    BEGIN(fmi3DeserializeFMUState);
    REQUIRE(serializedState && FMUState, "fmi3DeserializeFMUState: serializedState or FMUState is NULL");
    return STATUS(wmi_deserialize_state(c, "fmi3DeserializeFMUState", serializedState, size, FMUState));
}

/* ---------------------------------------------------------------- directional and adjoint derivatives
 * The Jacobian of the unknowns (outputs, the state derivatives qd and qdd) with respect to the knowns (the states
 * q and qd, the inputs): forward mode gives J seed, adjoint mode seed^T J, column by column from wm_tangent. */

/* The rows that a list of value references stands for, array elements in order; as many as the importer passes
 * (repeats too, as FMI 2.0 takes them), so they live on the C heap. */
typedef struct {
    size_t n;
    unsigned *rows;
} RowList;

/* The rows of the value references, each checked to be a known (or unknown), n_expected of them. */
static bool rows_of(WmInstance *c, const char *function, const fmi3ValueReference vr[], size_t nvr, bool known,
                    size_t n_expected, RowList *out) {
    out->n = 0;
    out->rows = NULL;
    size_t n = 0;
    for (size_t i = 0; i < nvr; i++) {
        const int v = wm3_variable_of(layout_of(c), vr[i]);
        if (v < 0 || vr[i] >= WM_N_REALS)
            return wmi_fail(c, "%s: %u is not the value reference of a Float64 %s", function, (unsigned)vr[i],
                            known ? "input or state" : "output, state or derivative");
        const Wm3Variable *var = &layout_of(c)->var[v];
        for (unsigned k = 0; k < var->count; k++)
            if (!(known ? wmi_known_row(var->first + k) : wmi_unknown_row(var->first + k)))
                return wmi_fail(c, "%s: %s is not %s", function, wm_name_of[var->first + k],
                                known ? "an input or a state" : "an output, a state or a derivative");
        n += var->count;
    }
    if (n != n_expected)
        return wmi_fail(c, "%s: the %s stand for %zu values, not %zu", function, known ? "knowns" : "unknowns", n,
                        n_expected);
    out->rows = (unsigned *)malloc((n ? n : 1) * sizeof *out->rows);
    if (!out->rows) return wmi_fail(c, "%s: out of memory for %zu values", function, n);
    for (size_t i = 0; i < nvr; i++) {
        const Wm3Variable *var = &layout_of(c)->var[wm3_variable_of(layout_of(c), vr[i])];
        for (unsigned k = 0; k < var->count; k++) out->rows[out->n++] = var->first + k;
    }
    return true;
}

#define CHECK_DERIVATIVE_ARGS(function)                                                                      \
    REQUIRE((nUnknowns == 0 || unknowns) && (nKnowns == 0 || knowns) && (nSeed == 0 || seed) &&            \
                (nSensitivity == 0 || sensitivity),                                                        \
            "%s: an array argument is NULL", function)

/* J seed into sensitivity; false (failed) if a seed or a result is not a finite number. */
static bool directional(WmInstance *c, const RowList *kn, const RowList *un, const fmi3Float64 seed[],
                        fmi3Float64 sensitivity[]) {
    static const char function[] = "fmi3GetDirectionalDerivative";
    WmModel d;
    memset(&d, 0, sizeof d);
    for (size_t i = 0; i < kn->n; i++) {
        if (!isfinite(seed[i]))
            return wmi_fail(c, "%s: seed %g of %s is not a finite number", function, seed[i], wm_name_of[kn->rows[i]]);
        *wmi_real_ptr(&d, kn->rows[i]) += seed[i];
    }
    wmi_refresh(c);
    WmModel t;
    wmi_tangent(c, &d, &t);
    for (size_t i = 0; i < un->n; i++) {
        sensitivity[i] = *wmi_real_ptr(&t, un->rows[i]);
        if (!wmi_finite_result(c, function, wm_name_of[un->rows[i]], sensitivity[i])) return false;
    }
    return true;
}

/* seed^T J into sensitivity, one forward tangent per known; false (failed) if a number is not finite. */
static bool adjoint(WmInstance *c, const RowList *kn, const RowList *un, const fmi3Float64 seed[],
                    fmi3Float64 sensitivity[]) {
    static const char function[] = "fmi3GetAdjointDerivative";
    for (size_t i = 0; i < un->n; i++)
        if (!isfinite(seed[i]))
            return wmi_fail(c, "%s: seed %g of %s is not a finite number", function, seed[i], wm_name_of[un->rows[i]]);
    wmi_refresh(c);
    for (size_t j = 0; j < kn->n; j++) {
        WmModel d, t;
        memset(&d, 0, sizeof d);
        *wmi_real_ptr(&d, kn->rows[j]) = 1.0;
        wmi_tangent(c, &d, &t);
        double s = 0.0;
        for (size_t i = 0; i < un->n; i++) s += seed[i] * *wmi_real_ptr(&t, un->rows[i]);
        sensitivity[j] = s;
        if (!wmi_finite_result(c, function, wm_name_of[kn->rows[j]], s)) return false;
    }
    return true;
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    BEGIN(fmi3GetDirectionalDerivative);
    CHECK_DERIVATIVE_ARGS("fmi3GetDirectionalDerivative");
    RowList kn, un = {0, NULL};
    const bool ok = rows_of(c, "fmi3GetDirectionalDerivative", knowns, nKnowns, true, nSeed, &kn) &&
                    rows_of(c, "fmi3GetDirectionalDerivative", unknowns, nUnknowns, false, nSensitivity, &un) &&
                    directional(c, &kn, &un, seed, sensitivity);
    free(kn.rows);
    free(un.rows);
    return STATUS(ok);
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    BEGIN(fmi3GetAdjointDerivative);
    CHECK_DERIVATIVE_ARGS("fmi3GetAdjointDerivative");
    RowList un, kn = {0, NULL};
    const bool ok = rows_of(c, "fmi3GetAdjointDerivative", unknowns, nUnknowns, false, nSeed, &un) &&
                    rows_of(c, "fmi3GetAdjointDerivative", knowns, nKnowns, true, nSensitivity, &kn) &&
                    adjoint(c, &kn, &un, seed, sensitivity);
    free(kn.rows);
    free(un.rows);
    return STATUS(ok);
}

/* ---------------------------------------------------------------- Model Exchange */

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    BEGIN(fmi3UpdateDiscreteStates);
    REQUIRE(discreteStatesNeedUpdate && terminateSimulation && nominalsOfContinuousStatesChanged &&
                valuesOfContinuousStatesChanged && nextEventTimeDefined && nextEventTime,
            "fmi3UpdateDiscreteStates: an output argument is NULL");
    wmi_update_discrete_states(c);
    *discreteStatesNeedUpdate = false;
    *terminateSimulation = false;
    *nominalsOfContinuousStatesChanged = false;
    *valuesOfContinuousStatesChanged = false;
    *nextEventTimeDefined = false;
    *nextEventTime = 0.0;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    BEGIN(fmi3EnterContinuousTimeMode);
    c->state = ContinuousTimeMode;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN(fmi3CompletedIntegratorStep);
    REQUIRE(enterEventMode && terminateSimulation,
            "fmi3CompletedIntegratorStep: enterEventMode or terminateSimulation is NULL");
    *enterEventMode = false;
    *terminateSimulation = false;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    BEGIN(fmi3SetTime);
    REQUIRE(isfinite(time), "fmi3SetTime: time %g is not a finite number", time);
    c->model.time = time;
    return fmi3OK;
}

#define CHECK_N(function, array, n, expected)                                                       \
    REQUIRE(array || (n) == 0, "%s: the array is NULL", function);                                  \
    if (!wmi_check_count(c, function, n, expected)) return fmi3Error

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t nx) {
    BEGIN(fmi3SetContinuousStates);
    CHECK_N("fmi3SetContinuousStates", x, nx, WM_NX);
    return STATUS(wmi_set_continuous_states(c, "fmi3SetContinuousStates", x, nx));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nx) {
    BEGIN(fmi3GetContinuousStateDerivatives);
    CHECK_N("fmi3GetContinuousStateDerivatives", derivatives, nx, WM_NX);
    return STATUS(wmi_get_derivatives(c, "fmi3GetContinuousStateDerivatives", derivatives));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t ni) {
    BEGIN(fmi3GetEventIndicators);
    CHECK_N("fmi3GetEventIndicators", eventIndicators, ni, WM_NZ);
    wmi_get_event_indicators(c, eventIndicators);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t nx) {
    BEGIN(fmi3GetContinuousStates);
    CHECK_N("fmi3GetContinuousStates", x, nx, WM_NX);
    wmi_get_continuous_states(c, x);
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 x_nominal[], size_t nx) {
    BEGIN(fmi3GetNominalsOfContinuousStates);
    CHECK_N("fmi3GetNominalsOfContinuousStates", x_nominal, nx, WM_NX);
    wmi_get_nominals(x_nominal);
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) {
    BEGIN(fmi3GetNumberOfEventIndicators);
    REQUIRE(n, "fmi3GetNumberOfEventIndicators: nEventIndicators is NULL");
    *n = WM_NZ;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) {
    BEGIN(fmi3GetNumberOfContinuousStates);
    REQUIRE(n, "fmi3GetNumberOfContinuousStates: nContinuousStates is NULL");
    *n = WM_NX;
    return fmi3OK;
}

/* ---------------------------------------------------------------- Co-Simulation */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    BEGIN(fmi3EnterStepMode);
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)orders;
    (void)values;
    (void)nValues;
    BEGIN(fmi3GetOutputDerivatives);
    REQUIRE(nvr == 0, "fmi3GetOutputDerivatives: the FMU gives no output derivatives (maxOutputDerivativeOrder=0; "
                      "value reference %u)", vr ? (unsigned)vr[0] : 0u);
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN(fmi3DoStep);
    REQUIRE(eventHandlingNeeded && terminateSimulation && earlyReturn && lastSuccessfulTime,
            "fmi3DoStep: an output argument is NULL");
    *eventHandlingNeeded = false;
    *terminateSimulation = false;
    *earlyReturn = false;
    *lastSuccessfulTime = c->model.time; /* the step's start, until the step succeeds */
    if (!wmi_do_step(c, "fmi3DoStep", currentCommunicationPoint, communicationStepSize)) return fmi3Error;
    *lastSuccessfulTime = c->model.time;
    return fmi3OK;
}

/* ---------------------------------------------------------------- Scheduled Execution: not supported */

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)activationTime;
    BEGIN(fmi3ActivateModelPartition);
    return FAIL("fmi3ActivateModelPartition: the FMU has no Scheduled Execution (clock %u)", (unsigned)clockReference);
}
