/* The thin FMI 3.0 layer over model.c, beside the FMI 2.0 one (fmi2.c): the state machines of FMI 3.0
 * (Model Exchange and Co-Simulation, no Event Mode in Co-Simulation), argument checks, logging through the
 * importer's logMessage, FMU state (de)serialisation, directional and adjoint derivatives.  Variables come from
 * the one table (variables.h) with the rows BASE[1..n] made FMI 3.0 arrays (variables3.c).  Every rejected call
 * returns fmi3Error with a logged message and puts the instance into the error state, from which only
 * fmi3SetFMUState, fmi3Reset, fmi3FreeInstance and the getters (for diagnosis) lead on; nothing here aborts. */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "model.h"
#include "variables.h"
#include "variables3.h"

typedef enum {
    Instantiated = 1 << 0,
    InitializationMode = 1 << 1,
    EventMode = 1 << 2,
    ContinuousTimeMode = 1 << 3,
    StepMode = 1 << 4,
    Terminated = 1 << 5,
    Error = 1 << 6,
} MachineState;

#define ANY_STATE (Instantiated | InitializationMode | EventMode | ContinuousTimeMode | StepMode | Terminated | Error)
#define READABLE (InitializationMode | EventMode | ContinuousTimeMode | StepMode | Terminated | Error)

enum { ME = 1, CS = 2, BOTH = ME | CS };

typedef enum { LOG_EVENTS, LOG_WARNING, LOG_ERROR, LOG_CALLS, N_LOG_CATEGORIES } LogCategory;
static const char *const log_category_names[N_LOG_CATEGORIES] = {"logEvents", "logStatusWarning", "logStatusError",
                                                                 "logCalls"};

typedef enum { C_parameter, C_calculatedParameter, C_input, C_output, C_local, C_independent } Causality;
typedef enum { V_constant, V_fixed, V_tunable, V_discrete, V_continuous } Variability;
#define WM_CAUSALITY(ID, NAME, CAUSALITY, ...) C_##CAUSALITY,
#define WM_VARIABILITY(ID, NAME, CAUSALITY, VARIABILITY, ...) V_##VARIABILITY,
#define WM_NAME(ID, NAME, ...) NAME,
static const unsigned char causality_of[WM_N_VARIABLES] = {WM_REALS(WM_CAUSALITY) WM_BOOLEANS(WM_CAUSALITY)};
static const unsigned char variability_of[WM_N_VARIABLES] = {WM_REALS(WM_VARIABILITY) WM_BOOLEANS(WM_VARIABILITY)};
static const char *const name_of[WM_N_VARIABLES] = {WM_REALS(WM_NAME) WM_BOOLEANS(WM_NAME)};
#undef WM_CAUSALITY
#undef WM_VARIABILITY
#undef WM_NAME

typedef struct {
    WmModel model;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logger;
    char *name;
    int type;
    MachineState state;
    bool log_on[N_LOG_CATEGORIES];
    bool outputs_stale;
    bool initial_stale;
    bool stop_time_defined;
    double stop_time;
    bool logged_saturated[WM_NQ], logged_at_limit[WM_NQ];
    Wm3Layout layout;
} Instance;

static const char *state_name(MachineState s) {
    switch (s) {
        case Instantiated: return "Instantiated";
        case InitializationMode: return "Initialization Mode";
        case EventMode: return "Event Mode";
        case ContinuousTimeMode: return "Continuous-Time Mode";
        case StepMode: return "Step Mode";
        case Terminated: return "Terminated";
        case Error: return "Error";
    }
    return "unknown";
}

/* FMI 3.0's logMessage takes the message as it is (no printf format, so nothing to escape) and no instance name,
 * so the name goes in front of the message. */
static void vlog(fmi3LogMessageCallback logger, fmi3InstanceEnvironment env, const char *name, fmi3Status status,
                 const char *category, const char *fmt, va_list ap) {
    if (!logger) return;
    char msg[1024], full[1280];
    vsnprintf(msg, sizeof msg, fmt, ap);
    if (name)
        snprintf(full, sizeof full, "[%.200s] %s", name, msg);
    else
        snprintf(full, sizeof full, "%s", msg);
    logger(env, status, category, full);
}

static void log_to(Instance *c, LogCategory cat, fmi3Status status, const char *fmt, ...) {
    if (!c->log_on[cat]) return;
    va_list ap;
    va_start(ap, fmt);
    vlog(c->logger, c->env, c->name, status, log_category_names[cat], fmt, ap);
    va_end(ap);
}

/* Log an error (whatever the debug-logging settings) and enter the error state; returns fmi3Error. */
static fmi3Status fail(Instance *c, const char *fmt, ...) {
    c->state = Error;
    va_list ap;
    va_start(ap, fmt);
    vlog(c->logger, c->env, c->name, fmi3Error, log_category_names[LOG_ERROR], fmt, ap);
    va_end(ap);
    return fmi3Error;
}

static bool allowed(Instance *c, const char *function, int states, int types) {
    if (!(c->type & types)) {
        fail(c, "%s: not a function of %s", function, c->type == ME ? "Model Exchange" : "Co-Simulation");
        return false;
    }
    if (!(c->state & states)) {
        fail(c, "%s: not allowed in state %s", function, state_name(c->state));
        return false;
    }
    log_to(c, LOG_CALLS, fmi3OK, "%s", function);
    return true;
}

#define BEGIN(function, states, types)   \
    Instance *c = (Instance *)instance; \
    if (!c) return fmi3Error;           \
    if (!allowed(c, function, states, types)) return fmi3Error

#define REQUIRE(cond, ...) \
    if (!(cond)) return fail(c, __VA_ARGS__)

static double *real_ptr(WmModel *m, unsigned row) {
    switch (row) {
#define WM_REAL_CASE(ID, NAME, CAUSALITY, VARIABILITY, INITIAL, START, UNIT, FIELD, ...) \
    case ID: return &m->FIELD;
        WM_REALS(WM_REAL_CASE)
#undef WM_REAL_CASE
        default: return NULL;
    }
}

static bool *boolean_ptr(WmModel *m, unsigned row) {
    switch (row) {
#define WM_BOOLEAN_CASE(ID, NAME, CAUSALITY, VARIABILITY, INITIAL, START, UNIT, FIELD, ...) \
    case ID: return &m->FIELD;
        WM_BOOLEANS(WM_BOOLEAN_CASE)
#undef WM_BOOLEAN_CASE
        default: return NULL;
    }
}

static void refresh(Instance *c) {
    if (c->initial_stale) {
        wm_initialize(&c->model);
        c->initial_stale = false;
        c->outputs_stale = false;
    } else if (c->outputs_stale) {
        wm_update_outputs(&c->model);
        c->outputs_stale = false;
    }
}

static bool check_parameters(Instance *c, const char *function) {
    char msg[256];
    if (wm_check_parameters(&c->model, msg, sizeof msg)) return true;
    fail(c, "%s: invalid parameter: %s", function, msg);
    return false;
}

static void log_flag_changes(Instance *c) {
    if (!c->log_on[LOG_EVENTS]) return;
    refresh(c);
    for (int i = 0; i < WM_NQ; i++) {
        if (c->model.out.saturated[i] != c->logged_saturated[i])
            log_to(c, LOG_EVENTS, fmi3OK, "t = %.9g: joint %d %s its actuator bound", c->model.time, i + 1,
                   c->model.out.saturated[i] ? "reached" : "left");
        if (c->model.out.at_limit[i] != c->logged_at_limit[i])
            log_to(c, LOG_EVENTS, fmi3OK, "t = %.9g: joint %d %s its end stop", c->model.time, i + 1,
                   c->model.out.at_limit[i] ? "entered" : "left");
        c->logged_saturated[i] = c->model.out.saturated[i];
        c->logged_at_limit[i] = c->model.out.at_limit[i];
    }
}

static bool has_visible_character(const char *s) {
    if (!s) return false;
    for (; *s; s++)
        if (*s != ' ' && *s != '\t' && *s != '\n' && *s != '\r' && *s != '\v' && *s != '\f') return true;
    return false;
}

static void log_without_instance(fmi3LogMessageCallback logger, fmi3InstanceEnvironment env, fmi3Status status,
                                 const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(logger, env, NULL, status, log_category_names[status == fmi3Warning ? LOG_WARNING : LOG_ERROR], fmt, ap);
    va_end(ap);
}

/* ---------------------------------------------------------------- inquire version, instantiate, free */

const char *fmi3GetVersion(void) { return fmi3Version; }

static Instance *instantiate(int type, const char *function, fmi3String instanceName, fmi3String instantiationToken,
                             fmi3String resourcePath, fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                             fmi3LogMessageCallback logger) {
#define REJECT(...)                                                 \
    do {                                                            \
        log_without_instance(logger, env, fmi3Error, __VA_ARGS__); \
        return NULL;                                                \
    } while (0)
    if (!has_visible_character(instanceName))
        REJECT("%s: instanceName must be non-empty, with a character that is not white space", function);
    char token[WM_GUID_SIZE];
    wm_guid(token);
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
            log_without_instance(logger, env, fmi3Warning,
                                 "%s: resourcePath '%.200s' is not an absolute path with a trailing separator; the FMU "
                                 "has no resources and ignores it",
                                 function, resourcePath);
    }
    Instance *c = (Instance *)calloc(1, sizeof(Instance));
    const size_t len = strlen(instanceName);
    char *name = c ? (char *)malloc(len + 1) : NULL;
    if (!name) {
        free(c);
        log_without_instance(logger, env, fmi3Error, "%s: out of memory", function);
        return NULL;
    }
    memcpy(name, instanceName, len + 1);
    c->env = env;
    c->logger = logger;
    c->name = name;
    c->type = type;
    c->state = Instantiated;
    for (int i = 0; i < N_LOG_CATEGORIES; i++) c->log_on[i] = loggingOn || i == LOG_ERROR || i == LOG_WARNING;
    wm_set_defaults(&c->model);
    wm3_layout(&c->layout);
    c->initial_stale = true;
    return c;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)visible;
    return instantiate(ME, "fmi3InstantiateModelExchange", instanceName, instantiationToken, resourcePath, loggingOn,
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
        log_without_instance(logMessage, instanceEnvironment, fmi3Error,
                             "fmi3InstantiateCoSimulation: eventModeUsed = true, but the FMU has no Event Mode in "
                             "Co-Simulation (hasEventMode=false)");
        return NULL;
    }
    if (nRequiredIntermediateVariables != 0) {
        log_without_instance(logMessage, instanceEnvironment, fmi3Error,
                             "fmi3InstantiateCoSimulation: %zu intermediate variables required, but the FMU provides "
                             "no intermediate update (providesIntermediateUpdate=false)",
                             nRequiredIntermediateVariables);
        return NULL;
    }
    return instantiate(CS, "fmi3InstantiateCoSimulation", instanceName, instantiationToken, resourcePath, loggingOn,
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
    log_without_instance(logMessage, instanceEnvironment, fmi3Error,
                         "fmi3InstantiateScheduledExecution: the FMU does not support Scheduled Execution");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *c = (Instance *)instance;
    if (!c) return;
    log_to(c, LOG_CALLS, fmi3OK, "fmi3FreeInstance");
    free(c->name);
    free(c);
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    BEGIN("fmi3SetDebugLogging", ANY_STATE, BOTH);
    REQUIRE(nCategories == 0 || categories, "fmi3SetDebugLogging: categories is NULL but nCategories = %zu",
            nCategories);
    bool on[N_LOG_CATEGORIES];
    memcpy(on, c->log_on, sizeof on);
    if (nCategories == 0)
        for (int k = 0; k < N_LOG_CATEGORIES; k++) on[k] = loggingOn;
    for (size_t i = 0; i < nCategories; i++) {
        REQUIRE(categories[i], "fmi3SetDebugLogging: category %zu is NULL", i);
        int k = 0;
        while (k < N_LOG_CATEGORIES && strcmp(categories[i], log_category_names[k]) != 0) k++;
        REQUIRE(k < N_LOG_CATEGORIES, "fmi3SetDebugLogging: unknown log category '%.100s'", categories[i]);
        on[k] = loggingOn;
    }
    memcpy(c->log_on, on, sizeof on);
    return fmi3OK;
}

/* ---------------------------------------------------------------- initialisation, termination, reset */

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    BEGIN("fmi3EnterInitializationMode", Instantiated, BOTH);
    REQUIRE(!toleranceDefined || (isfinite(tolerance) && tolerance > 0.0),
            "fmi3EnterInitializationMode: tolerance %g must be a positive number", tolerance);
    REQUIRE(isfinite(startTime), "fmi3EnterInitializationMode: startTime %g is not a finite number", startTime);
    REQUIRE(!stopTimeDefined || (isfinite(stopTime) && stopTime >= startTime),
            "fmi3EnterInitializationMode: stopTime %g must be a number not before startTime %g", stopTime, startTime);
    if (!check_parameters(c, "fmi3EnterInitializationMode")) return fmi3Error;
    c->model.time = startTime;
    c->stop_time_defined = stopTimeDefined;
    c->stop_time = stopTime;
    c->state = InitializationMode;
    c->initial_stale = true;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    BEGIN("fmi3ExitInitializationMode", InitializationMode, BOTH);
    if (!check_parameters(c, "fmi3ExitInitializationMode")) return fmi3Error;
    refresh(c);
    for (int i = 0; i < WM_NQ; i++) {
        c->logged_saturated[i] = c->model.out.saturated[i];
        c->logged_at_limit[i] = c->model.out.at_limit[i];
    }
    c->state = c->type == ME ? EventMode : StepMode;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    /* Co-Simulation has no Event Mode here (hasEventMode=false): the call is refused for it. */
    BEGIN("fmi3EnterEventMode", ContinuousTimeMode, ME);
    c->state = EventMode;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    BEGIN("fmi3Terminate", EventMode | ContinuousTimeMode | StepMode, BOTH);
    c->state = Terminated;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    BEGIN("fmi3Reset", ANY_STATE, BOTH);
    wm_set_defaults(&c->model);
    c->state = Instantiated;
    c->initial_stale = true;
    c->outputs_stale = false;
    c->stop_time_defined = false;
    c->stop_time = 0.0;
    return fmi3OK;
}

/* ---------------------------------------------------------------- getting and setting values */

/* The FMI 3.0 variable of vr with its row range; false (and the error state) if vr is none of type `real`. */
static bool resolve(Instance *c, const char *function, fmi3ValueReference vr, bool real, unsigned *first,
                    unsigned *count) {
    const int v = wm3_variable_of(&c->layout, vr);
    if (v < 0 || (vr < WM_N_REALS) != real) {
        fail(c, "%s: %u is not the value reference of a%s variable", function, (unsigned)vr,
             real ? " Float64" : " Boolean");
        return false;
    }
    *first = c->layout.var[v].first;
    *count = c->layout.var[v].count;
    return true;
}

/* The number of values that the value references stand for; false if one is unknown or nValues is wrong. */
static bool count_values(Instance *c, const char *function, const fmi3ValueReference vr[], size_t nvr, bool real,
                         size_t nValues, bool allow_event_indicators) {
    size_t n = 0;
    for (size_t i = 0; i < nvr; i++) {
        unsigned first = 0, count = 0;
        if (allow_event_indicators && vr[i] == WM3_VR_EVENT_INDICATORS) {
            n += WM_NZ;
            continue;
        }
        if (!resolve(c, function, vr[i], real, &first, &count)) return false;
        n += count;
    }
    if (n != nValues) {
        fail(c, "%s: the value references stand for %zu values, not nValues = %zu", function, n, nValues);
        return false;
    }
    return true;
}

#define CHECK_ARRAYS(function, nvr, values, nValues)                                                           \
    REQUIRE(((nvr) == 0 || vr) && ((nValues) == 0 || (values)), "%s: valueReferences or values is NULL (nvr = %zu)", \
            function, (nvr))

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    BEGIN("fmi3GetFloat64", READABLE, BOTH);
    CHECK_ARRAYS("fmi3GetFloat64", nvr, values, nValues);
    if (!count_values(c, "fmi3GetFloat64", vr, nvr, true, nValues, true)) return fmi3Error;
    refresh(c);
    size_t j = 0;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == WM3_VR_EVENT_INDICATORS) {
            wm_event_indicators(&c->model, values + j);
            j += WM_NZ;
            continue;
        }
        unsigned first = 0, count = 0;
        resolve(c, "fmi3GetFloat64", vr[i], true, &first, &count);
        for (unsigned k = 0; k < count; k++) values[j++] = *real_ptr(&c->model, first + k);
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues) {
    BEGIN("fmi3GetBoolean", READABLE, BOTH);
    CHECK_ARRAYS("fmi3GetBoolean", nvr, values, nValues);
    if (!count_values(c, "fmi3GetBoolean", vr, nvr, false, nValues, false)) return fmi3Error;
    refresh(c);
    size_t j = 0;
    for (size_t i = 0; i < nvr; i++) {
        unsigned first = 0, count = 0;
        resolve(c, "fmi3GetBoolean", vr[i], false, &first, &count);
        for (unsigned k = 0; k < count; k++) values[j++] = *boolean_ptr(&c->model, first + k);
    }
    return fmi3OK;
}

/* Whether row may be set in the current state (FMI 3.0: parameters before initialisation ends, tunable ones in
 * Event and Step Mode; inputs in every state but Terminated, continuous ones also in Continuous-Time Mode). */
static bool settable(Instance *c, const char *function, unsigned row) {
    switch (causality_of[row]) {
        case C_input: return true;
        case C_parameter:
            if (c->state & (Instantiated | InitializationMode)) return true;
            if (variability_of[row] == V_tunable && (c->state & (EventMode | StepMode))) return true;
            fail(c, "%s: %s is a fixed parameter and cannot be set in state %s (only before initialisation ends)",
                 function, name_of[row], state_name(c->state));
            return false;
        default:
            fail(c, "%s: %s is not an input or a parameter and cannot be set", function, name_of[row]);
            return false;
    }
}

#define SET_STATES (Instantiated | InitializationMode | EventMode | ContinuousTimeMode | StepMode)

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    BEGIN("fmi3SetFloat64", SET_STATES, BOTH);
    CHECK_ARRAYS("fmi3SetFloat64", nvr, values, nValues);
    if (!count_values(c, "fmi3SetFloat64", vr, nvr, true, nValues, false)) return fmi3Error;
    /* Check every value first so that a rejected call changes nothing. */
    bool parameter_set = false;
    size_t j = 0;
    for (size_t i = 0; i < nvr; i++) {
        unsigned first = 0, count = 0;
        resolve(c, "fmi3SetFloat64", vr[i], true, &first, &count);
        for (unsigned k = 0; k < count; k++, j++) {
            if (!settable(c, "fmi3SetFloat64", first + k)) return fmi3Error;
            REQUIRE(isfinite(values[j]), "fmi3SetFloat64: %s = %g is not a finite number", name_of[first + k],
                    values[j]);
            parameter_set |= causality_of[first + k] == C_parameter;
        }
    }
    j = 0;
    for (size_t i = 0; i < nvr; i++) {
        unsigned first = 0, count = 0;
        resolve(c, "fmi3SetFloat64", vr[i], true, &first, &count);
        for (unsigned k = 0; k < count; k++) *real_ptr(&c->model, first + k) = values[j++];
    }
    c->outputs_stale = true;
    if (parameter_set) {
        if (c->state & (Instantiated | InitializationMode)) {
            c->initial_stale = true;
        } else {
            wm_calculate_parameters(&c->model);
            if (!check_parameters(c, "fmi3SetFloat64")) return fmi3Error;
        }
    }
    return fmi3OK;
}

/* In Continuous-Time Mode only continuous inputs may change; the FMU's Booleans are all outputs. */
fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues) {
    BEGIN("fmi3SetBoolean", Instantiated | InitializationMode | EventMode | StepMode, BOTH);
    CHECK_ARRAYS("fmi3SetBoolean", nvr, values, nValues);
    if (!count_values(c, "fmi3SetBoolean", vr, nvr, false, nValues, false)) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) {
        unsigned first = 0, count = 0;
        resolve(c, "fmi3SetBoolean", vr[i], false, &first, &count);
        for (unsigned k = 0; k < count; k++)
            if (!settable(c, "fmi3SetBoolean", first + k)) return fmi3Error;
    }
    return fmi3OK;
}

/* The types of which the FMU has no variable: any value reference is unknown. */
#define NO_VARIABLES_OF_TYPE(TYPE, STATES)                                                                        \
    fmi3Status fmi3Get##TYPE(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3##TYPE values[], \
                             size_t nValues) {                                                                    \
        BEGIN("fmi3Get" #TYPE, READABLE, BOTH);                                                                   \
        CHECK_ARRAYS("fmi3Get" #TYPE, nvr, values, nValues);                                                      \
        REQUIRE(nvr == 0, "fmi3Get" #TYPE ": %u is not the value reference of a " #TYPE " (the FMU has none)",    \
                (unsigned)vr[0]);                                                                                 \
        REQUIRE(nValues == 0, "fmi3Get" #TYPE ": nValues = %zu with no value references", nValues);              \
        return fmi3OK;                                                                                            \
    }                                                                                                             \
    fmi3Status fmi3Set##TYPE(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,                    \
                             const fmi3##TYPE values[], size_t nValues) {                                         \
        BEGIN("fmi3Set" #TYPE, STATES, BOTH);                                                                     \
        CHECK_ARRAYS("fmi3Set" #TYPE, nvr, values, nValues);                                                      \
        REQUIRE(nvr == 0, "fmi3Set" #TYPE ": %u is not the value reference of a " #TYPE " (the FMU has none)",    \
                (unsigned)vr[0]);                                                                                 \
        REQUIRE(nValues == 0, "fmi3Set" #TYPE ": nValues = %zu with no value references", nValues);              \
        return fmi3OK;                                                                                            \
    }

#define DISCRETE_SET_STATES (Instantiated | InitializationMode | EventMode | StepMode)
NO_VARIABLES_OF_TYPE(Float32, SET_STATES)
NO_VARIABLES_OF_TYPE(Int8, DISCRETE_SET_STATES)
NO_VARIABLES_OF_TYPE(UInt8, DISCRETE_SET_STATES)
NO_VARIABLES_OF_TYPE(Int16, DISCRETE_SET_STATES)
NO_VARIABLES_OF_TYPE(UInt16, DISCRETE_SET_STATES)
NO_VARIABLES_OF_TYPE(Int32, DISCRETE_SET_STATES)
NO_VARIABLES_OF_TYPE(UInt32, DISCRETE_SET_STATES)
NO_VARIABLES_OF_TYPE(Int64, DISCRETE_SET_STATES)
NO_VARIABLES_OF_TYPE(UInt64, DISCRETE_SET_STATES)
NO_VARIABLES_OF_TYPE(String, DISCRETE_SET_STATES)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    BEGIN("fmi3GetBinary", READABLE, BOTH);
    REQUIRE((nvr == 0 || vr) && (nValues == 0 || (values && valueSizes)), "fmi3GetBinary: an array is NULL");
    REQUIRE(nvr == 0, "fmi3GetBinary: %u is not the value reference of a Binary (the FMU has none)",
            (unsigned)vr[0]);
    return fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    BEGIN("fmi3SetBinary", DISCRETE_SET_STATES, BOTH);
    REQUIRE((nvr == 0 || vr) && (nValues == 0 || (values && valueSizes)), "fmi3SetBinary: an array is NULL");
    REQUIRE(nvr == 0, "fmi3SetBinary: %u is not the value reference of a Binary (the FMU has none)",
            (unsigned)vr[0]);
    return fmi3OK;
}

/* ---------------------------------------------------------------- clocks and structural parameters: none */

#define NO_CLOCKS(function)                                                            \
    BEGIN(function, ANY_STATE, BOTH);                                                   \
    return fail(c, "%s: the FMU has no clocks (value reference %u)", function,          \
                nvr > 0 && vr ? (unsigned)vr[0] : 0u)

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)values;
    NO_CLOCKS("fmi3GetClock");
}
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)values;
    NO_CLOCKS("fmi3SetClock");
}
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)intervals;
    (void)qualifiers;
    NO_CLOCKS("fmi3GetIntervalDecimal");
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    NO_CLOCKS("fmi3GetIntervalFraction");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[]) {
    (void)shifts;
    NO_CLOCKS("fmi3GetShiftDecimal");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)counters;
    (void)resolutions;
    NO_CLOCKS("fmi3GetShiftFraction");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)intervals;
    NO_CLOCKS("fmi3SetIntervalDecimal");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)counters;
    (void)resolutions;
    NO_CLOCKS("fmi3SetIntervalFraction");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)shifts;
    NO_CLOCKS("fmi3SetShiftDecimal");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)counters;
    (void)resolutions;
    NO_CLOCKS("fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    BEGIN("fmi3EvaluateDiscreteStates", 0, BOTH);
    return fmi3OK;
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    /* Only for FMUs with structural parameters, which this one has not. */
    BEGIN("fmi3EnterConfigurationMode", 0, BOTH);
    return fmi3OK;
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    BEGIN("fmi3ExitConfigurationMode", 0, BOTH);
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)nDependencies;
    BEGIN("fmi3GetNumberOfVariableDependencies", ANY_STATE, BOTH);
    return fail(c, "fmi3GetNumberOfVariableDependencies: not provided (providesPerElementDependencies=false; "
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
    BEGIN("fmi3GetVariableDependencies", ANY_STATE, BOTH);
    return fail(c, "fmi3GetVariableDependencies: not provided (providesPerElementDependencies=false; value "
                   "reference %u)", (unsigned)dependent);
}

/* ---------------------------------------------------------------- FMU state
 * A state is its serialised bytes: a header, the machine state, the interface type, the stop time and every
 * Float64 of the table, with a checksum that catches garbage given to fmi3DeserializeFMUState. */

#define STATE_MAGIC 0x574d5333u /* "WMS3" */

typedef struct {
    uint32_t magic;
    uint32_t size;
    uint64_t checksum;
    uint32_t machine_state;
    uint32_t fmu_type;
    uint32_t stop_time_defined;
    uint32_t reserved;
    double stop_time;
    double reals[WM_N_REALS];
} SerializedState;

static uint64_t checksum_of(const SerializedState *s) {
    const unsigned char *b = (const unsigned char *)&s->machine_state;
    const size_t n = sizeof *s - offsetof(SerializedState, machine_state);
    uint64_t h = 14695981039346656037ULL ^ 3u;
    for (size_t i = 0; i < n; i++) h = (h ^ b[i]) * 1099511628211ULL;
    return h;
}

static void capture(Instance *c, SerializedState *s) {
    memset(s, 0, sizeof *s);
    s->magic = STATE_MAGIC;
    s->size = (uint32_t)sizeof *s;
    s->machine_state = (uint32_t)c->state;
    s->fmu_type = (uint32_t)c->type;
    s->stop_time_defined = c->stop_time_defined ? 1u : 0u;
    s->stop_time = c->stop_time;
    for (unsigned row = 0; row < WM_N_REALS; row++) s->reals[row] = *real_ptr(&c->model, row);
    s->checksum = checksum_of(s);
}

static bool valid_state(Instance *c, const char *function, const SerializedState *s) {
    if (s->magic != STATE_MAGIC || s->size != sizeof *s || s->checksum != checksum_of(s)) {
        fail(c, "%s: the bytes are not an FMU state of this FMU (wrong header or checksum)", function);
        return false;
    }
    if (s->fmu_type != (uint32_t)c->type) {
        fail(c, "%s: the FMU state is of a %s instance, this one is %s", function,
             s->fmu_type == ME ? "Model Exchange" : "Co-Simulation", c->type == ME ? "Model Exchange" : "Co-Simulation");
        return false;
    }
    const uint32_t m = s->machine_state;
    const uint32_t possible = c->type == ME ? (Instantiated | InitializationMode | EventMode | ContinuousTimeMode |
                                               Terminated | Error)
                                            : (Instantiated | InitializationMode | StepMode | Terminated | Error);
    if (m == 0 || (m & (m - 1)) != 0 || !(m & possible)) {
        fail(c, "%s: the FMU state holds an unknown machine state %u", function, (unsigned)m);
        return false;
    }
    if (s->stop_time_defined > 1u || (s->stop_time_defined && !isfinite(s->stop_time))) {
        fail(c, "%s: the FMU state holds an invalid stop time", function);
        return false;
    }
    return true;
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    BEGIN("fmi3GetFMUState", ANY_STATE, BOTH);
    REQUIRE(FMUState, "fmi3GetFMUState: FMUState is NULL");
    SerializedState *s = (SerializedState *)*FMUState;
    if (!s) {
        s = (SerializedState *)malloc(sizeof *s);
        REQUIRE(s, "fmi3GetFMUState: out of memory");
    }
    capture(c, s);
    *FMUState = s;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    BEGIN("fmi3SetFMUState", ANY_STATE, BOTH);
    REQUIRE(FMUState, "fmi3SetFMUState: FMUState is NULL");
    const SerializedState *s = (const SerializedState *)FMUState;
    if (!valid_state(c, "fmi3SetFMUState", s)) return fmi3Error;
    WmModel restored = c->model;
    for (unsigned row = 0; row < WM_N_REALS; row++) *real_ptr(&restored, row) = s->reals[row];
    const MachineState restored_state = (MachineState)s->machine_state;
    for (unsigned row = 0; row < WM_N_REALS; row++)
        REQUIRE(isfinite(s->reals[row]), "fmi3SetFMUState: %s in the FMU state is not a finite number", name_of[row]);
    char msg[256] = "";
    REQUIRE((restored_state & (Instantiated | InitializationMode)) || wm_check_parameters(&restored, msg, sizeof msg),
            "fmi3SetFMUState: the FMU state is invalid: %s", msg);
    c->model = restored;
    wm_calculate_parameters(&c->model);
    c->state = restored_state;
    c->stop_time_defined = s->stop_time_defined != 0;
    c->stop_time = s->stop_time;
    c->outputs_stale = true;
    c->initial_stale = (c->state & (Instantiated | InitializationMode)) != 0;
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    BEGIN("fmi3FreeFMUState", ANY_STATE, BOTH);
    if (!FMUState || !*FMUState) return fmi3OK;
    free(*FMUState);
    *FMUState = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    BEGIN("fmi3SerializedFMUStateSize", ANY_STATE, BOTH);
    REQUIRE(FMUState && size, "fmi3SerializedFMUStateSize: FMUState or size is NULL");
    *size = sizeof(SerializedState);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    BEGIN("fmi3SerializeFMUState", ANY_STATE, BOTH);
    REQUIRE(FMUState && serializedState, "fmi3SerializeFMUState: FMUState or serializedState is NULL");
    REQUIRE(size >= sizeof(SerializedState), "fmi3SerializeFMUState: size %zu is below the %zu bytes needed", size,
            sizeof(SerializedState));
    memcpy(serializedState, FMUState, sizeof(SerializedState));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    BEGIN("fmi3DeserializeFMUState", ANY_STATE, BOTH);
    REQUIRE(serializedState && FMUState, "fmi3DeserializeFMUState: serializedState or FMUState is NULL");
    REQUIRE(size == sizeof(SerializedState), "fmi3DeserializeFMUState: %zu bytes given, an FMU state has %zu", size,
            sizeof(SerializedState));
    SerializedState copy;
    memcpy(&copy, serializedState, sizeof copy);
    if (!valid_state(c, "fmi3DeserializeFMUState", &copy)) return fmi3Error;
    SerializedState *s = (SerializedState *)*FMUState;
    if (!s) {
        s = (SerializedState *)malloc(sizeof *s);
        REQUIRE(s, "fmi3DeserializeFMUState: out of memory");
    }
    *s = copy;
    *FMUState = s;
    return fmi3OK;
}

/* ---------------------------------------------------------------- directional and adjoint derivatives
 * The Jacobian of the unknowns (outputs, the state derivatives qd and qdd) with respect to the knowns (the states
 * q and qd, the inputs): forward mode gives J seed, adjoint mode seed^T J, column by column from wm_tangent. */

/* Seeds and tangents live in a WmModel laid out like the real one, so the table's field of each row finds them. */
static bool known_row(WmModel *seed, unsigned row) {
    double *p = real_ptr(seed, row);
    return p && (causality_of[row] == C_input || (p >= seed->x && p < seed->x + WM_NX));
}

static bool unknown_row(unsigned row) {
    return row < WM_N_REALS && (causality_of[row] == C_output || causality_of[row] == C_local);
}

typedef struct {
    size_t n;
    unsigned rows[WM_N_VARIABLES];
} RowList;

/* The rows of the value references, each checked to be a known (or unknown). */
static bool rows_of(Instance *c, const char *function, const fmi3ValueReference vr[], size_t nvr, bool known,
                    size_t n_expected, RowList *out) {
    WmModel probe;
    memset(&probe, 0, sizeof probe);
    out->n = 0;
    for (size_t i = 0; i < nvr; i++) {
        unsigned first = 0, count = 0;
        const int v = wm3_variable_of(&c->layout, vr[i]);
        if (v < 0 || vr[i] >= WM_N_REALS) {
            fail(c, "%s: %u is not the value reference of a Float64 %s", function, (unsigned)vr[i],
                 known ? "input or state" : "output, state or derivative");
            return false;
        }
        first = c->layout.var[v].first;
        count = c->layout.var[v].count;
        for (unsigned k = 0; k < count; k++) {
            const bool ok = known ? known_row(&probe, first + k) : unknown_row(first + k);
            if (!ok) {
                fail(c, "%s: %s is not %s", function, name_of[first + k],
                     known ? "an input or a state" : "an output, a state or a derivative");
                return false;
            }
            if (out->n == WM_N_VARIABLES) {
                fail(c, "%s: more than %d values", function, WM_N_VARIABLES);
                return false;
            }
            out->rows[out->n++] = first + k;
        }
    }
    if (out->n != n_expected) {
        fail(c, "%s: the %s stand for %zu values, not %zu", function, known ? "knowns" : "unknowns", out->n,
             n_expected);
        return false;
    }
    return true;
}

#define CHECK_DERIVATIVE_ARGS(function)                                                                      \
    REQUIRE((nUnknowns == 0 || unknowns) && (nKnowns == 0 || knowns) && (nSeed == 0 || seed) &&            \
                (nSensitivity == 0 || sensitivity),                                                        \
            "%s: an array argument is NULL", function)

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    BEGIN("fmi3GetDirectionalDerivative", READABLE, BOTH);
    CHECK_DERIVATIVE_ARGS("fmi3GetDirectionalDerivative");
    RowList kn, un;
    if (!rows_of(c, "fmi3GetDirectionalDerivative", knowns, nKnowns, true, nSeed, &kn)) return fmi3Error;
    if (!rows_of(c, "fmi3GetDirectionalDerivative", unknowns, nUnknowns, false, nSensitivity, &un)) return fmi3Error;
    WmModel d;
    memset(&d, 0, sizeof d);
    for (size_t i = 0; i < kn.n; i++) {
        REQUIRE(isfinite(seed[i]), "fmi3GetDirectionalDerivative: seed %g of %s is not a finite number", seed[i],
                name_of[kn.rows[i]]);
        *real_ptr(&d, kn.rows[i]) += seed[i];
    }
    refresh(c);
    WmModel t;
    memset(&t, 0, sizeof t);
    wm_tangent(&c->model, d.x, d.tau_cmd, &t.out);
    memcpy(t.x, d.x, sizeof t.x); /* the states' own tangents are their seeds */
    for (size_t i = 0; i < un.n; i++) sensitivity[i] = *real_ptr(&t, un.rows[i]);
    return fmi3OK;
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    BEGIN("fmi3GetAdjointDerivative", READABLE, BOTH);
    CHECK_DERIVATIVE_ARGS("fmi3GetAdjointDerivative");
    RowList kn, un;
    if (!rows_of(c, "fmi3GetAdjointDerivative", unknowns, nUnknowns, false, nSeed, &un)) return fmi3Error;
    if (!rows_of(c, "fmi3GetAdjointDerivative", knowns, nKnowns, true, nSensitivity, &kn)) return fmi3Error;
    for (size_t i = 0; i < un.n; i++)
        REQUIRE(isfinite(seed[i]), "fmi3GetAdjointDerivative: seed %g of %s is not a finite number", seed[i],
                name_of[un.rows[i]]);
    refresh(c);
    /* sensitivity_j = sum_i seed_i dUnknown_i/dKnown_j: one forward tangent per known. */
    for (size_t j = 0; j < kn.n; j++) {
        WmModel d, t;
        memset(&d, 0, sizeof d);
        memset(&t, 0, sizeof t);
        *real_ptr(&d, kn.rows[j]) = 1.0;
        wm_tangent(&c->model, d.x, d.tau_cmd, &t.out);
        memcpy(t.x, d.x, sizeof t.x);
        double s = 0.0;
        for (size_t i = 0; i < un.n; i++) s += seed[i] * *real_ptr(&t, un.rows[i]);
        sensitivity[j] = s;
    }
    return fmi3OK;
}

/* ---------------------------------------------------------------- Model Exchange */

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    BEGIN("fmi3UpdateDiscreteStates", EventMode, BOTH);
    REQUIRE(discreteStatesNeedUpdate && terminateSimulation && nominalsOfContinuousStatesChanged &&
                valuesOfContinuousStatesChanged && nextEventTimeDefined && nextEventTime,
            "fmi3UpdateDiscreteStates: an output argument is NULL");
    log_flag_changes(c);
    *discreteStatesNeedUpdate = false;
    *terminateSimulation = false;
    *nominalsOfContinuousStatesChanged = false;
    *valuesOfContinuousStatesChanged = false;
    *nextEventTimeDefined = false;
    *nextEventTime = 0.0;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    BEGIN("fmi3EnterContinuousTimeMode", EventMode, ME);
    c->state = ContinuousTimeMode;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN("fmi3CompletedIntegratorStep", ContinuousTimeMode, ME);
    REQUIRE(enterEventMode && terminateSimulation,
            "fmi3CompletedIntegratorStep: enterEventMode or terminateSimulation is NULL");
    *enterEventMode = false;
    *terminateSimulation = false;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    BEGIN("fmi3SetTime", ContinuousTimeMode, ME);
    REQUIRE(isfinite(time), "fmi3SetTime: time %g is not a finite number", time);
    c->model.time = time;
    return fmi3OK;
}

#define CHECK_N(function, array, n, expected)                                                       \
    REQUIRE(array || (n) == 0, "%s: the array is NULL", function);                                  \
    REQUIRE((n) == (expected), "%s: the FMU has %d, not %zu, of them", function, (int)(expected), (size_t)(n))

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t nx) {
    BEGIN("fmi3SetContinuousStates", ContinuousTimeMode, ME);
    CHECK_N("fmi3SetContinuousStates", x, nx, WM_NX);
    for (size_t i = 0; i < nx; i++)
        REQUIRE(isfinite(x[i]), "fmi3SetContinuousStates: x[%zu] = %g is not a finite number", i, x[i]);
    memcpy(c->model.x, x, sizeof c->model.x);
    c->outputs_stale = true;
    return fmi3OK;
}

#define ME_READABLE (InitializationMode | EventMode | ContinuousTimeMode | Terminated | Error)

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nx) {
    BEGIN("fmi3GetContinuousStateDerivatives", ME_READABLE, ME);
    CHECK_N("fmi3GetContinuousStateDerivatives", derivatives, nx, WM_NX);
    refresh(c);
    wm_derivatives(&c->model, c->model.x, derivatives);
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t ni) {
    BEGIN("fmi3GetEventIndicators", ME_READABLE, ME);
    CHECK_N("fmi3GetEventIndicators", eventIndicators, ni, WM_NZ);
    refresh(c);
    wm_event_indicators(&c->model, eventIndicators);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t nx) {
    BEGIN("fmi3GetContinuousStates", ME_READABLE, ME);
    CHECK_N("fmi3GetContinuousStates", x, nx, WM_NX);
    refresh(c);
    memcpy(x, c->model.x, sizeof c->model.x);
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 x_nominal[], size_t nx) {
    BEGIN("fmi3GetNominalsOfContinuousStates", Instantiated | ME_READABLE, ME);
    CHECK_N("fmi3GetNominalsOfContinuousStates", x_nominal, nx, WM_NX);
    for (size_t i = 0; i < nx; i++) x_nominal[i] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) {
    BEGIN("fmi3GetNumberOfEventIndicators", ANY_STATE, ME);
    REQUIRE(n, "fmi3GetNumberOfEventIndicators: nEventIndicators is NULL");
    *n = WM_NZ;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) {
    BEGIN("fmi3GetNumberOfContinuousStates", ANY_STATE, ME);
    REQUIRE(n, "fmi3GetNumberOfContinuousStates: nContinuousStates is NULL");
    *n = WM_NX;
    return fmi3OK;
}

/* ---------------------------------------------------------------- Co-Simulation */

#define MAX_SUBSTEPS 1.0e8

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    /* Only from Event Mode, which Co-Simulation here never enters (hasEventMode=false). */
    BEGIN("fmi3EnterStepMode", 0, CS);
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)orders;
    (void)values;
    (void)nValues;
    BEGIN("fmi3GetOutputDerivatives", StepMode | Terminated | Error, CS);
    REQUIRE(nvr == 0, "fmi3GetOutputDerivatives: the FMU gives no output derivatives (maxOutputDerivativeOrder=0; "
                      "value reference %u)", vr ? (unsigned)vr[0] : 0u);
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN("fmi3DoStep", StepMode, CS);
    WmModel *m = &c->model;
    REQUIRE(eventHandlingNeeded && terminateSimulation && earlyReturn && lastSuccessfulTime,
            "fmi3DoStep: an output argument is NULL");
    *eventHandlingNeeded = false;
    *terminateSimulation = false;
    *earlyReturn = false;
    *lastSuccessfulTime = m->time;
    REQUIRE(isfinite(communicationStepSize) && communicationStepSize > 0.0,
            "fmi3DoStep: communicationStepSize %g must be a positive number", communicationStepSize);
    REQUIRE(isfinite(currentCommunicationPoint) &&
                fabs(currentCommunicationPoint - m->time) <= 1e-9 * (1.0 + fabs(m->time)),
            "fmi3DoStep: currentCommunicationPoint %.17g is not the FMU's time %.17g", currentCommunicationPoint,
            m->time);
    const double end = currentCommunicationPoint + communicationStepSize;
    REQUIRE(!c->stop_time_defined || end <= c->stop_time + 1e-12 * (1.0 + fabs(c->stop_time)),
            "fmi3DoStep: the step to %.17g goes past the stop time %.17g", end, c->stop_time);
    REQUIRE(wm_substeps(&m->p, communicationStepSize) <= MAX_SUBSTEPS,
            "fmi3DoStep: a step of %g s takes more than %g substeps of h_int = %g s", communicationStepSize,
            MAX_SUBSTEPS, m->p.h_int);
    wm_advance(m, communicationStepSize);
    m->time = end;
    wm_update_outputs(m);
    c->outputs_stale = false;
    for (int i = 0; i < WM_NX; i++)
        REQUIRE(isfinite(m->x[i]), "fmi3DoStep: the state diverged (x[%d] = %g at t = %g)", i, m->x[i], end);
    *lastSuccessfulTime = end;
    log_flag_changes(c);
    return fmi3OK;
}

/* ---------------------------------------------------------------- Scheduled Execution: not supported */

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)activationTime;
    BEGIN("fmi3ActivateModelPartition", 0, 0);
    return fail(c, "fmi3ActivateModelPartition: the FMU has no Scheduled Execution (clock %u)", (unsigned)clockReference);
}
