/* The thin FMI 2.0 layer over model.c: the state machine of the standard's call-sequence tables, argument
 * checks, logging through the environment's callback, FMU state (de)serialisation and directional
 * derivatives.  Every rejected call returns fmi2Error with a logged message and puts the instance into the
 * error state, as FMI 2.0 section 2.1.3 asks; nothing here aborts the process. */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"
#include "variables.h"

typedef enum {
    Instantiated = 1 << 0,
    InitializationMode = 1 << 1,
    EventMode = 1 << 2,
    ContinuousTimeMode = 1 << 3,
    StepComplete = 1 << 4,
    StepFailed = 1 << 5,
    StepCanceled = 1 << 6,
    Terminated = 1 << 7,
    Error = 1 << 8,
} MachineState;

#define ANY_STATE (Instantiated | InitializationMode | EventMode | ContinuousTimeMode | StepComplete | StepFailed | \
                   StepCanceled | Terminated | Error)
/* Where the values of variables can be read (FMI 2.0 tables 3.2.3 and 4.2.4). */
#define READABLE (InitializationMode | EventMode | ContinuousTimeMode | StepComplete | StepFailed | StepCanceled | \
                  Terminated | Error)

enum { ME = 1, CS = 2, BOTH = ME | CS };

typedef enum { LOG_EVENTS, LOG_WARNING, LOG_ERROR, LOG_CALLS, N_LOG_CATEGORIES } LogCategory;
static const char *const log_category_names[N_LOG_CATEGORIES] = {"logEvents", "logStatusWarning", "logStatusError",
                                                                 "logCalls"};

/* Causality and variability of every value reference, from the table. */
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
    fmi2CallbackFunctions cb;
    char *name;
    int type;
    MachineState state;
    bool log_on[N_LOG_CATEGORIES];
    bool outputs_stale;  /* inputs, states or time changed since m->out was computed */
    bool initial_stale;  /* a parameter changed before or during initialisation */
    bool stop_time_defined;
    double stop_time;
    bool logged_saturated[WM_NQ], logged_at_limit[WM_NQ];
} Instance;

static const char *state_name(MachineState s) {
    switch (s) {
        case Instantiated: return "Instantiated";
        case InitializationMode: return "Initialization Mode";
        case EventMode: return "Event Mode";
        case ContinuousTimeMode: return "Continuous-Time Mode";
        case StepComplete: return "Step Complete";
        case StepFailed: return "Step Failed";
        case StepCanceled: return "Step Canceled";
        case Terminated: return "Terminated";
        case Error: return "Error";
    }
    return "unknown";
}

/* The logger takes a printf format: a message goes through it with every '%' doubled. */
static void vlog(const fmi2CallbackFunctions *cb, const char *name, fmi2Status status, const char *category,
                 const char *fmt, va_list ap) {
    if (!cb || !cb->logger) return;
    char msg[1024], escaped[2048];
    vsnprintf(msg, sizeof msg, fmt, ap);
    size_t j = 0;
    for (size_t i = 0; msg[i] && j + 2 < sizeof escaped; i++) {
        if (msg[i] == '%') escaped[j++] = '%';
        escaped[j++] = msg[i];
    }
    escaped[j] = '\0';
    cb->logger(cb->componentEnvironment, name ? name : "", status, category, escaped);
}

static void log_to(Instance *c, LogCategory cat, fmi2Status status, const char *fmt, ...) {
    if (!c->log_on[cat]) return;
    va_list ap;
    va_start(ap, fmt);
    vlog(&c->cb, c->name, status, log_category_names[cat], fmt, ap);
    va_end(ap);
}

/* Log an error and enter the error state; returns fmi2Error for `return fail(...)`.  An error reaches the
 * logger whatever the debug-logging categories say: FMI 2.0 (2.1.3) promises a message with every fmi2Error. */
static fmi2Status fail(Instance *c, const char *fmt, ...) {
    c->state = Error;
    va_list ap;
    va_start(ap, fmt);
    vlog(&c->cb, c->name, fmi2Error, log_category_names[LOG_ERROR], fmt, ap);
    va_end(ap);
    return fmi2Error;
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
    log_to(c, LOG_CALLS, fmi2OK, "%s", function);
    return true;
}

/* The entry of every function that takes an instance. */
#define BEGIN(function, states, types)                   \
    Instance *c = (Instance *)component;                 \
    if (!c) return fmi2Error;                            \
    if (!allowed(c, function, states, types)) return fmi2Error

#define REQUIRE(cond, ...) \
    if (!(cond)) return fail(c, __VA_ARGS__)

static double *real_ptr(WmModel *m, fmi2ValueReference vr) {
    switch (vr) {
#define WM_REAL_CASE(ID, NAME, CAUSALITY, VARIABILITY, INITIAL, START, UNIT, FIELD, ...) \
    case ID: return &m->FIELD;
        WM_REALS(WM_REAL_CASE)
#undef WM_REAL_CASE
        default: return NULL;
    }
}

static bool *boolean_ptr(WmModel *m, fmi2ValueReference vr) {
    switch (vr) {
#define WM_BOOLEAN_CASE(ID, NAME, CAUSALITY, VARIABILITY, INITIAL, START, UNIT, FIELD, ...) \
    case ID: return &m->FIELD;
        WM_BOOLEANS(WM_BOOLEAN_CASE)
#undef WM_BOOLEAN_CASE
        default: return NULL;
    }
}

/* Bring m->out (and, before initialisation is done, the states) up to date with what was set. */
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
            log_to(c, LOG_EVENTS, fmi2OK, "t = %.9g: joint %d %s its actuator bound", c->model.time, i + 1,
                   c->model.out.saturated[i] ? "reached" : "left");
        if (c->model.out.at_limit[i] != c->logged_at_limit[i])
            log_to(c, LOG_EVENTS, fmi2OK, "t = %.9g: joint %d %s its end stop", c->model.time, i + 1,
                   c->model.out.at_limit[i] ? "entered" : "left");
        c->logged_saturated[i] = c->model.out.saturated[i];
        c->logged_at_limit[i] = c->model.out.at_limit[i];
    }
}

/* Log through the callbacks when there is no instance yet. */
static void log_without_instance(const fmi2CallbackFunctions *cb, const char *name, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(cb, name, fmi2Error, log_category_names[LOG_ERROR], fmt, ap);
    va_end(ap);
}

static bool has_visible_character(const char *s) {
    if (!s) return false;
    for (; *s; s++)
        if (*s != ' ' && *s != '\t' && *s != '\n' && *s != '\r' && *s != '\v' && *s != '\f') return true;
    return false;
}

/* ---------------------------------------------------------------- common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)visible;
    if (!functions) return NULL;
#define REJECT(...)                                            \
    do {                                                       \
        log_without_instance(functions, instanceName, __VA_ARGS__); \
        return NULL;                                           \
    } while (0)
    if (!functions->allocateMemory || !functions->freeMemory) {
        REJECT("fmi2Instantiate: the callback functions allocateMemory and freeMemory are required");
    }
    if (!has_visible_character(instanceName))
        REJECT("fmi2Instantiate: instanceName must be non-empty, with a character that is not white space");
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation)
        REJECT("fmi2Instantiate: unknown fmuType %d", (int)fmuType);
    char guid[WM_GUID_SIZE];
    wm_guid(guid);
    if (!fmuGUID || strcmp(fmuGUID, guid) != 0)
        REJECT("fmi2Instantiate: GUID '%s' does not match this FMU's '%s'", fmuGUID ? fmuGUID : "(null)", guid);
#undef REJECT
    Instance *c = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    const size_t len = strlen(instanceName);
    char *name = c ? (char *)functions->allocateMemory(len + 1, 1) : NULL;
    if (!name) {
        if (c) functions->freeMemory(c);
        log_without_instance(functions, instanceName, "fmi2Instantiate: out of memory");
        return NULL;
    }
    memcpy(name, instanceName, len + 1);
    memset(c, 0, sizeof *c);
    c->cb = *functions;
    c->name = name;
    c->type = fmuType == fmi2ModelExchange ? ME : CS;
    c->state = Instantiated;
    for (int i = 0; i < N_LOG_CATEGORIES; i++) c->log_on[i] = loggingOn || i == LOG_ERROR || i == LOG_WARNING;
    wm_set_defaults(&c->model);
    c->initial_stale = true;
    /* The FMU has no resources and never reads the location, so a bad one is only a warning; FMI 2.0 (2.1.5)
     * asks for a URI ("file:///..."), and NULL or empty says there are none. */
    if (fmuResourceLocation && fmuResourceLocation[0] && strncmp(fmuResourceLocation, "file:", 5) != 0)
        log_to(c, LOG_WARNING, fmi2Warning,
               "fmi2Instantiate: fmuResourceLocation '%.200s' is not a file: URI; the FMU has no resources and "
               "does not read it", fmuResourceLocation);
    return c;
}


void fmi2FreeInstance(fmi2Component component) {
    Instance *c = (Instance *)component;
    if (!c) return;
    log_to(c, LOG_CALLS, fmi2OK, "fmi2FreeInstance");
    const fmi2CallbackFreeMemory free_memory = c->cb.freeMemory;
    free_memory(c->name);
    free_memory(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component component, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    BEGIN("fmi2SetDebugLogging", ANY_STATE, BOTH);
    REQUIRE(nCategories == 0 || categories, "fmi2SetDebugLogging: categories is NULL but nCategories = %zu",
            nCategories);
    bool on[N_LOG_CATEGORIES];
    memcpy(on, c->log_on, sizeof on);
    if (nCategories == 0)
        for (int k = 0; k < N_LOG_CATEGORIES; k++) on[k] = loggingOn;
    for (size_t i = 0; i < nCategories; i++) {
        REQUIRE(categories[i], "fmi2SetDebugLogging: category %zu is NULL", i);
        int k = 0;
        while (k < N_LOG_CATEGORIES && strcmp(categories[i], log_category_names[k]) != 0) k++;
        REQUIRE(k < N_LOG_CATEGORIES, "fmi2SetDebugLogging: unknown log category '%s'", categories[i]);
        on[k] = loggingOn;
    }
    memcpy(c->log_on, on, sizeof on);
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component component, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    BEGIN("fmi2SetupExperiment", Instantiated, BOTH);
    REQUIRE(!toleranceDefined || (isfinite(tolerance) && tolerance > 0.0),
            "fmi2SetupExperiment: tolerance %g must be a positive number", tolerance);
    REQUIRE(isfinite(startTime), "fmi2SetupExperiment: startTime %g is not a finite number", startTime);
    REQUIRE(!stopTimeDefined || (isfinite(stopTime) && stopTime >= startTime),
            "fmi2SetupExperiment: stopTime %g must be a number not before startTime %g", stopTime, startTime);
    c->model.time = startTime;
    c->stop_time_defined = stopTimeDefined;
    c->stop_time = stopTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component component) {
    BEGIN("fmi2EnterInitializationMode", Instantiated, BOTH);
    if (!check_parameters(c, "fmi2EnterInitializationMode")) return fmi2Error;
    c->state = InitializationMode;
    c->initial_stale = true;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component component) {
    BEGIN("fmi2ExitInitializationMode", InitializationMode, BOTH);
    if (!check_parameters(c, "fmi2ExitInitializationMode")) return fmi2Error;
    refresh(c);
    for (int i = 0; i < WM_NQ; i++) {
        c->logged_saturated[i] = c->model.out.saturated[i];
        c->logged_at_limit[i] = c->model.out.at_limit[i];
    }
    c->state = c->type == ME ? EventMode : StepComplete;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component component) {
    BEGIN("fmi2Terminate", EventMode | ContinuousTimeMode | StepComplete | StepFailed, BOTH);
    c->state = Terminated;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component component) {
    BEGIN("fmi2Reset", ANY_STATE, BOTH);
    wm_set_defaults(&c->model);
    c->state = Instantiated;
    c->initial_stale = true;
    c->stop_time_defined = false;
    return fmi2OK;
}

/* ---------------------------------------------------------------- getting and setting values */

#define CHECK_ARRAYS(function, nvr, values)                                                              \
    REQUIRE((nvr) == 0 || (vr && (values)), "%s: vr or value is NULL with nvr = %zu", function, (nvr))

fmi2Status fmi2GetReal(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    BEGIN("fmi2GetReal", READABLE, BOTH);
    CHECK_ARRAYS("fmi2GetReal", nvr, value);
    refresh(c);
    for (size_t i = 0; i < nvr; i++) {
        const double *p = real_ptr(&c->model, vr[i]);
        REQUIRE(p, "fmi2GetReal: %u is not the value reference of a Real", (unsigned)vr[i]);
        value[i] = *p;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    BEGIN("fmi2GetBoolean", READABLE, BOTH);
    CHECK_ARRAYS("fmi2GetBoolean", nvr, value);
    refresh(c);
    for (size_t i = 0; i < nvr; i++) {
        const bool *p = boolean_ptr(&c->model, vr[i]);
        REQUIRE(p, "fmi2GetBoolean: %u is not the value reference of a Boolean", (unsigned)vr[i]);
        value[i] = *p ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    BEGIN("fmi2GetInteger", READABLE, BOTH);
    CHECK_ARRAYS("fmi2GetInteger", nvr, value);
    REQUIRE(nvr == 0, "fmi2GetInteger: %u is not the value reference of an Integer (the FMU has none)",
            (unsigned)vr[0]);
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    BEGIN("fmi2GetString", READABLE, BOTH);
    CHECK_ARRAYS("fmi2GetString", nvr, value);
    REQUIRE(nvr == 0, "fmi2GetString: %u is not the value reference of a String (the FMU has none)",
            (unsigned)vr[0]);
    return fmi2OK;
}

/* Whether the variable vr may be set in the instance's current state (FMI 2.0 tables 3.2.3 and 4.2.4). */
static bool settable(Instance *c, const char *function, fmi2ValueReference vr) {
    switch (causality_of[vr]) {
        case C_input: return true;
        case C_parameter:
            if (c->state & (Instantiated | InitializationMode)) return true;
            if (variability_of[vr] == V_tunable && (c->state & (EventMode | StepComplete))) return true;
            fail(c, "%s: %s is a fixed parameter and cannot be set in state %s (only before initialisation ends)",
                 function, name_of[vr], state_name(c->state));
            return false;
        default:
            fail(c, "%s: %s is not an input or a parameter and cannot be set", function, name_of[vr]);
            return false;
    }
}

#define SET_STATES (Instantiated | InitializationMode | EventMode | ContinuousTimeMode | StepComplete)

fmi2Status fmi2SetReal(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    BEGIN("fmi2SetReal", SET_STATES, BOTH);
    CHECK_ARRAYS("fmi2SetReal", nvr, value);
    /* Check every value first so that a rejected call changes nothing. */
    bool parameter_set = false;
    for (size_t i = 0; i < nvr; i++) {
        REQUIRE(real_ptr(&c->model, vr[i]), "fmi2SetReal: %u is not the value reference of a Real",
                (unsigned)vr[i]);
        if (!settable(c, "fmi2SetReal", vr[i])) return fmi2Error;
        REQUIRE(isfinite(value[i]), "fmi2SetReal: %s = %g is not a finite number", name_of[vr[i]], value[i]);
        parameter_set |= causality_of[vr[i]] == C_parameter;
    }
    for (size_t i = 0; i < nvr; i++) *real_ptr(&c->model, vr[i]) = value[i];
    c->outputs_stale = true;
    if (parameter_set) {
        if (c->state & (Instantiated | InitializationMode)) {
            c->initial_stale = true;
        } else {
            wm_calculate_parameters(&c->model);
            if (!check_parameters(c, "fmi2SetReal")) return fmi2Error;
        }
    }
    return fmi2OK;
}

/* In Continuous-Time Mode only continuous Real inputs may change (FMI 2.0 table 3.2.3). */
#define SET_DISCRETE_STATES (Instantiated | InitializationMode | EventMode | StepComplete)

fmi2Status fmi2SetBoolean(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    BEGIN("fmi2SetBoolean", SET_DISCRETE_STATES, BOTH);
    CHECK_ARRAYS("fmi2SetBoolean", nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        REQUIRE(boolean_ptr(&c->model, vr[i]), "fmi2SetBoolean: %u is not the value reference of a Boolean",
                (unsigned)vr[i]);
        if (!settable(c, "fmi2SetBoolean", vr[i])) return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    BEGIN("fmi2SetInteger", SET_DISCRETE_STATES, BOTH);
    CHECK_ARRAYS("fmi2SetInteger", nvr, value);
    REQUIRE(nvr == 0, "fmi2SetInteger: %u is not the value reference of an Integer (the FMU has none)",
            (unsigned)vr[0]);
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    BEGIN("fmi2SetString", SET_DISCRETE_STATES, BOTH);
    CHECK_ARRAYS("fmi2SetString", nvr, value);
    REQUIRE(nvr == 0, "fmi2SetString: %u is not the value reference of a String (the FMU has none)",
            (unsigned)vr[0]);
    return fmi2OK;
}

/* ---------------------------------------------------------------- FMU state
 * A state is its serialised bytes: a header, the instance's machine state and every Real of the table.  One
 * format serves get/set and (de)serialisation, and a checksum catches garbage given to fmi2DeSerializeFMUstate. */

#define STATE_MAGIC 0x574d5332u /* "WMS2" */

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
    uint64_t h = 14695981039346656037ULL;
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
    for (fmi2ValueReference vr = 0; vr < WM_N_REALS; vr++) s->reals[vr] = *real_ptr(&c->model, vr);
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
                                            : (Instantiated | InitializationMode | StepComplete | StepFailed |
                                               StepCanceled | Terminated | Error);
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

fmi2Status fmi2GetFMUstate(fmi2Component component, fmi2FMUstate *FMUstate) {
    BEGIN("fmi2GetFMUstate", ANY_STATE, BOTH);
    REQUIRE(FMUstate, "fmi2GetFMUstate: FMUstate is NULL");
    SerializedState *s = (SerializedState *)*FMUstate;
    if (!s) {
        s = (SerializedState *)c->cb.allocateMemory(1, sizeof *s);
        REQUIRE(s, "fmi2GetFMUstate: out of memory");
    }
    capture(c, s);
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component component, fmi2FMUstate FMUstate) {
    BEGIN("fmi2SetFMUstate", ANY_STATE, BOTH);
    REQUIRE(FMUstate, "fmi2SetFMUstate: FMUstate is NULL");
    const SerializedState *s = (const SerializedState *)FMUstate;
    if (!valid_state(c, "fmi2SetFMUstate", s)) return fmi2Error;
    WmModel restored = c->model;
    for (fmi2ValueReference vr = 0; vr < WM_N_REALS; vr++) *real_ptr(&restored, vr) = s->reals[vr];
    const MachineState restored_state = (MachineState)s->machine_state;
    /* Before initialisation ends the parameters may be half-set; they are checked when it does. */
    char msg[256];
    REQUIRE((restored_state & (Instantiated | InitializationMode)) || wm_check_parameters(&restored, msg, sizeof msg),
            "fmi2SetFMUstate: the FMU state is invalid: %s", msg);
    for (fmi2ValueReference vr = 0; vr < WM_N_REALS; vr++)
        REQUIRE(isfinite(s->reals[vr]), "fmi2SetFMUstate: %s in the FMU state is not a finite number", name_of[vr]);
    c->model = restored;
    wm_calculate_parameters(&c->model);
    c->state = restored_state;
    c->stop_time_defined = s->stop_time_defined != 0;
    c->stop_time = s->stop_time;
    c->outputs_stale = true;
    c->initial_stale = (c->state & (Instantiated | InitializationMode)) != 0;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component component, fmi2FMUstate *FMUstate) {
    BEGIN("fmi2FreeFMUstate", ANY_STATE, BOTH);
    if (!FMUstate || !*FMUstate) return fmi2OK;
    c->cb.freeMemory(*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component component, fmi2FMUstate FMUstate, size_t *size) {
    BEGIN("fmi2SerializedFMUstateSize", ANY_STATE, BOTH);
    REQUIRE(FMUstate && size, "fmi2SerializedFMUstateSize: FMUstate or size is NULL");
    *size = sizeof(SerializedState);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component component, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    BEGIN("fmi2SerializeFMUstate", ANY_STATE, BOTH);
    REQUIRE(FMUstate && serializedState, "fmi2SerializeFMUstate: FMUstate or serializedState is NULL");
    REQUIRE(size >= sizeof(SerializedState), "fmi2SerializeFMUstate: size %zu is below the %zu bytes needed", size,
            sizeof(SerializedState));
    memcpy(serializedState, FMUstate, sizeof(SerializedState));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component component, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    BEGIN("fmi2DeSerializeFMUstate", ANY_STATE, BOTH);
    REQUIRE(serializedState && FMUstate, "fmi2DeSerializeFMUstate: serializedState or FMUstate is NULL");
    REQUIRE(size == sizeof(SerializedState), "fmi2DeSerializeFMUstate: %zu bytes given, an FMU state has %zu", size,
            sizeof(SerializedState));
    SerializedState copy;
    memcpy(&copy, serializedState, sizeof copy);
    if (!valid_state(c, "fmi2DeSerializeFMUstate", &copy)) return fmi2Error;
    SerializedState *s = (SerializedState *)*FMUstate;
    if (!s) {
        s = (SerializedState *)c->cb.allocateMemory(1, sizeof *s);
        REQUIRE(s, "fmi2DeSerializeFMUstate: out of memory");
    }
    *s = copy;
    *FMUstate = s;
    return fmi2OK;
}

/* ---------------------------------------------------------------- directional derivatives */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component component, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    BEGIN("fmi2GetDirectionalDerivative", READABLE, BOTH);
    REQUIRE((nUnknown == 0 || (vUnknown_ref && dvUnknown)) && (nKnown == 0 || (vKnown_ref && dvKnown)),
            "fmi2GetDirectionalDerivative: an array argument is NULL");
    /* The seeds and the tangents live in a WmModel laid out like the real one, so the table's field of each
     * value reference finds them. */
    WmModel seed;
    memset(&seed, 0, sizeof seed);
    for (size_t i = 0; i < nKnown; i++) {
        const fmi2ValueReference vr = vKnown_ref[i];
        double *p = real_ptr(&seed, vr);
        const bool is_known = p && (causality_of[vr] == C_input || (p >= seed.x && p < seed.x + WM_NX));
        REQUIRE(is_known, "fmi2GetDirectionalDerivative: %u is not an input or a state", (unsigned)vr);
        REQUIRE(isfinite(dvKnown[i]), "fmi2GetDirectionalDerivative: seed %g of %s is not a finite number",
                dvKnown[i], name_of[vr]);
        *p += dvKnown[i];
    }
    refresh(c);
    wm_tangent(&c->model, seed.x, seed.tau_cmd, &seed.out);
    for (size_t i = 0; i < nUnknown; i++) {
        const fmi2ValueReference vr = vUnknown_ref[i];
        const double *p = real_ptr(&seed, vr);
        const bool is_unknown = p && (causality_of[vr] == C_output || causality_of[vr] == C_local);
        REQUIRE(is_unknown, "fmi2GetDirectionalDerivative: %u is not an output, a state or a derivative",
                (unsigned)vr);
        dvUnknown[i] = *p;
    }
    return fmi2OK;
}

/* ---------------------------------------------------------------- Model Exchange */

fmi2Status fmi2EnterEventMode(fmi2Component component) {
    BEGIN("fmi2EnterEventMode", EventMode | ContinuousTimeMode, ME);
    c->state = EventMode;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component component, fmi2EventInfo *eventInfo) {
    BEGIN("fmi2NewDiscreteStates", EventMode, ME);
    REQUIRE(eventInfo, "fmi2NewDiscreteStates: eventInfo is NULL");
    log_flag_changes(c);
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component component) {
    BEGIN("fmi2EnterContinuousTimeMode", EventMode, ME);
    c->state = ContinuousTimeMode;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component component, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN("fmi2CompletedIntegratorStep", ContinuousTimeMode, ME);
    REQUIRE(enterEventMode && terminateSimulation,
            "fmi2CompletedIntegratorStep: enterEventMode or terminateSimulation is NULL");
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component component, fmi2Real time) {
    BEGIN("fmi2SetTime", EventMode | ContinuousTimeMode, ME);
    REQUIRE(isfinite(time), "fmi2SetTime: time %g is not a finite number", time);
    c->model.time = time;
    return fmi2OK;
}

#define CHECK_NX(function, array, n, expected)                                                                 \
    REQUIRE(array, "%s: the array is NULL", function);                                                         \
    REQUIRE((n) == (expected), "%s: the FMU has %d, not %zu, of them", function, (int)(expected), (size_t)(n))

fmi2Status fmi2SetContinuousStates(fmi2Component component, const fmi2Real x[], size_t nx) {
    BEGIN("fmi2SetContinuousStates", ContinuousTimeMode, ME);
    CHECK_NX("fmi2SetContinuousStates", x, nx, WM_NX);
    for (size_t i = 0; i < nx; i++)
        REQUIRE(isfinite(x[i]), "fmi2SetContinuousStates: x[%zu] = %g is not a finite number", i, x[i]);
    memcpy(c->model.x, x, sizeof c->model.x);
    c->outputs_stale = true;
    return fmi2OK;
}

#define ME_READABLE (InitializationMode | EventMode | ContinuousTimeMode | Terminated | Error)

fmi2Status fmi2GetDerivatives(fmi2Component component, fmi2Real derivatives[], size_t nx) {
    BEGIN("fmi2GetDerivatives", ME_READABLE, ME);
    CHECK_NX("fmi2GetDerivatives", derivatives, nx, WM_NX);
    refresh(c);
    wm_derivatives(&c->model, c->model.x, derivatives);
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component component, fmi2Real eventIndicators[], size_t ni) {
    BEGIN("fmi2GetEventIndicators", ME_READABLE, ME);
    CHECK_NX("fmi2GetEventIndicators", eventIndicators, ni, WM_NZ);
    refresh(c);
    wm_event_indicators(&c->model, eventIndicators);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component component, fmi2Real x[], size_t nx) {
    BEGIN("fmi2GetContinuousStates", ME_READABLE, ME);
    CHECK_NX("fmi2GetContinuousStates", x, nx, WM_NX);
    refresh(c);
    memcpy(x, c->model.x, sizeof c->model.x);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component component, fmi2Real x_nominal[], size_t nx) {
    BEGIN("fmi2GetNominalsOfContinuousStates", Instantiated | ME_READABLE, ME);
    CHECK_NX("fmi2GetNominalsOfContinuousStates", x_nominal, nx, WM_NX);
    for (size_t i = 0; i < nx; i++) x_nominal[i] = 1.0;
    return fmi2OK;
}

/* ---------------------------------------------------------------- Co-Simulation */

/* Substeps of one doStep beyond which the call is refused rather than left to run for hours. */
#define MAX_SUBSTEPS 1.0e8

fmi2Status fmi2DoStep(fmi2Component component, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    BEGIN("fmi2DoStep", StepComplete, CS);
    WmModel *m = &c->model;
    REQUIRE(isfinite(communicationStepSize) && communicationStepSize > 0.0,
            "fmi2DoStep: communicationStepSize %g must be a positive number", communicationStepSize);
    REQUIRE(isfinite(currentCommunicationPoint) &&
                fabs(currentCommunicationPoint - m->time) <= 1e-9 * (1.0 + fabs(m->time)),
            "fmi2DoStep: currentCommunicationPoint %.17g is not the FMU's time %.17g", currentCommunicationPoint,
            m->time);
    const double end = currentCommunicationPoint + communicationStepSize;
    REQUIRE(!c->stop_time_defined || end <= c->stop_time + 1e-12 * (1.0 + fabs(c->stop_time)),
            "fmi2DoStep: the step to %.17g goes past the stop time %.17g", end, c->stop_time);
    REQUIRE(wm_substeps(&m->p, communicationStepSize) <= MAX_SUBSTEPS,
            "fmi2DoStep: a step of %g s takes more than %g substeps of h_int = %g s", communicationStepSize,
            MAX_SUBSTEPS, m->p.h_int);
    wm_advance(m, communicationStepSize);
    m->time = end;
    wm_update_outputs(m);
    c->outputs_stale = false;
    for (int i = 0; i < WM_NX; i++)
        REQUIRE(isfinite(m->x[i]), "fmi2DoStep: the state diverged (x[%d] = %g at t = %g)", i, m->x[i], end);
    log_flag_changes(c);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component component) {
    /* doStep never returns fmi2Pending, so no step is ever in progress and no state allows this call. */
    BEGIN("fmi2CancelStep", 0, CS);
    return fmi2OK;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr;
    (void)order;
    (void)value;
    BEGIN("fmi2SetRealInputDerivatives", Instantiated | InitializationMode | StepComplete, CS);
    REQUIRE(nvr == 0, "fmi2SetRealInputDerivatives: the FMU does not interpolate inputs (canInterpolateInputs=false)");
    return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr;
    (void)order;
    (void)value;
    BEGIN("fmi2GetRealOutputDerivatives", StepComplete | StepFailed | StepCanceled | Terminated | Error, CS);
    REQUIRE(nvr == 0, "fmi2GetRealOutputDerivatives: the FMU gives no output derivatives (maxOutputDerivativeOrder=0)");
    return fmi2OK;
}

#define STATUS_STATES (StepComplete | StepFailed | StepCanceled | Terminated)

fmi2Status fmi2GetStatus(fmi2Component component, const fmi2StatusKind s, fmi2Status *value) {
    BEGIN("fmi2GetStatus", STATUS_STATES, CS);
    REQUIRE(value, "fmi2GetStatus: value is NULL");
    (void)s; /* only fmi2DoStepStatus is defined for fmi2Status, and it needs a pending step */
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component component, const fmi2StatusKind s, fmi2Real *value) {
    BEGIN("fmi2GetRealStatus", STATUS_STATES, CS);
    REQUIRE(value, "fmi2GetRealStatus: value is NULL");
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = c->model.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component component, const fmi2StatusKind s, fmi2Integer *value) {
    BEGIN("fmi2GetIntegerStatus", STATUS_STATES, CS);
    REQUIRE(value, "fmi2GetIntegerStatus: value is NULL");
    (void)s;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component component, const fmi2StatusKind s, fmi2Boolean *value) {
    BEGIN("fmi2GetBooleanStatus", STATUS_STATES, CS);
    REQUIRE(value, "fmi2GetBooleanStatus: value is NULL");
    if (s != fmi2Terminated) return fmi2Discard;
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component component, const fmi2StatusKind s, fmi2String *value) {
    BEGIN("fmi2GetStringStatus", STATUS_STATES, CS);
    REQUIRE(value, "fmi2GetStringStatus: value is NULL");
    (void)s;
    return fmi2Discard;
}
