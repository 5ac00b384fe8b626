/* The thin FMI 2.0 layer over model.c: the state machine of the standard's call-sequence tables, argument
 * checks, logging through the environment's callback, FMU state (de)serialisation and directional
 * derivatives.  Every rejected call returns fmi2Error with a logged message and puts the instance into the
 * error state, as FMI 2.0 section 2.1.3 asks; nothing here aborts the process.  What FMI 3.0 does alike (fmi3.c)
 * is the instance core, instance.c: this file has the FMI 2.0 signatures, argument conventions and states. */
#include <limits.h>
#include <math.h>
#include <string.h>

#include "fmi2Functions.h"
#include "instance.h"
#include "model.h"
#include "variables.h"

/* The core's states with their FMI 2.0 names, and the three only Co-Simulation of FMI 2.0 has. */
typedef enum {
    Instantiated = WM_INSTANTIATED,
    InitializationMode = WM_INITIALIZATION_MODE,
    EventMode = WM_EVENT_MODE,
    ContinuousTimeMode = WM_CONTINUOUS_TIME_MODE,
    StepComplete = WM_STEP_MODE,
    StepFailed = WM_FIRST_LAYER_STATE << 0,
    StepCanceled = WM_FIRST_LAYER_STATE << 1,
    Terminated = WM_FIRST_LAYER_STATE << 2,
    Error = WM_FIRST_LAYER_STATE << 3,
} MachineState;

#define ANY_STATE (Instantiated | InitializationMode | EventMode | ContinuousTimeMode | StepComplete | StepFailed | \
                   StepCanceled | Terminated | Error)
/* Where the values of variables can be read (FMI 2.0 tables 3.2.3 and 4.2.4). */
#define READABLE (InitializationMode | EventMode | ContinuousTimeMode | StepComplete | StepFailed | StepCanceled | \
                  Terminated | Error)
#define ME_READABLE (InitializationMode | EventMode | ContinuousTimeMode | Terminated | Error)
/* Where a Real may be set; which variable in which state is the core's wmi_settable (FMI 2.0 tables 3.2.3 and
 * 4.2.4 say the same as FMI 3.0). */
#define SET_STATES (Instantiated | InitializationMode | EventMode | ContinuousTimeMode | StepComplete)
/* In Continuous-Time Mode only continuous Real inputs may change (FMI 2.0 table 3.2.3). */
#define SET_DISCRETE_STATES (Instantiated | InitializationMode | EventMode | StepComplete)
#define STATUS_STATES (StepComplete | StepFailed | StepCanceled | Terminated)

/* The state machine in one table: every function that takes an instance, the machine states it may be called in
 * (FMI 2.0 tables 3.2.3 and 4.2.4) and the interface types that have it.  fmi2FreeInstance, allowed in every
 * state, is the one function that checks nothing. */
#define FMI2_CALLS(X)                                                                                       \
    X(fmi2SetDebugLogging, ANY_STATE, WM_BOTH)                                                              \
    X(fmi2SetupExperiment, Instantiated, WM_BOTH)                                                           \
    X(fmi2EnterInitializationMode, Instantiated, WM_BOTH)                                                   \
    X(fmi2ExitInitializationMode, InitializationMode, WM_BOTH)                                              \
    X(fmi2Terminate, EventMode | ContinuousTimeMode | StepComplete | StepFailed, WM_BOTH)                   \
    X(fmi2Reset, ANY_STATE, WM_BOTH)                                                                        \
    X(fmi2GetReal, READABLE, WM_BOTH)                                                                       \
    X(fmi2GetBoolean, READABLE, WM_BOTH)                                                                    \
    X(fmi2GetInteger, READABLE, WM_BOTH)                                                                    \
    X(fmi2GetString, READABLE, WM_BOTH)                                                                     \
    X(fmi2SetReal, SET_STATES, WM_BOTH)                                                                     \
    X(fmi2SetBoolean, SET_DISCRETE_STATES, WM_BOTH)                                                         \
    X(fmi2SetInteger, SET_DISCRETE_STATES, WM_BOTH)                                                         \
    X(fmi2SetString, SET_DISCRETE_STATES, WM_BOTH)                                                          \
    X(fmi2GetFMUstate, ANY_STATE, WM_BOTH)                                                                  \
    X(fmi2SetFMUstate, ANY_STATE, WM_BOTH)                                                                  \
    X(fmi2FreeFMUstate, ANY_STATE, WM_BOTH)                                                                 \
    X(fmi2SerializedFMUstateSize, ANY_STATE, WM_BOTH)                                                       \
    X(fmi2SerializeFMUstate, ANY_STATE, WM_BOTH)                                                            \
    X(fmi2DeSerializeFMUstate, ANY_STATE, WM_BOTH)                                                          \
    X(fmi2GetDirectionalDerivative, READABLE, WM_BOTH)                                                      \
    /* Model Exchange */                                                                                    \
    X(fmi2EnterEventMode, EventMode | ContinuousTimeMode, WM_ME)                                            \
    X(fmi2NewDiscreteStates, EventMode, WM_ME)                                                              \
    X(fmi2EnterContinuousTimeMode, EventMode, WM_ME)                                                        \
    X(fmi2CompletedIntegratorStep, ContinuousTimeMode, WM_ME)                                               \
    X(fmi2SetTime, EventMode | ContinuousTimeMode, WM_ME)                                                   \
    X(fmi2SetContinuousStates, ContinuousTimeMode, WM_ME)                                                   \
    X(fmi2GetDerivatives, ME_READABLE, WM_ME)                                                               \
    X(fmi2GetEventIndicators, ME_READABLE, WM_ME)                                                           \
    X(fmi2GetContinuousStates, ME_READABLE, WM_ME)                                                          \
    X(fmi2GetNominalsOfContinuousStates, Instantiated | ME_READABLE, WM_ME)                                 \
    /* Co-Simulation; doStep never returns fmi2Pending, so no step is ever in progress to cancel */         \
    X(fmi2DoStep, StepComplete, WM_CS)                                                                      \
    X(fmi2CancelStep, 0, WM_CS)                                                                             \
    X(fmi2SetRealInputDerivatives, Instantiated | InitializationMode | StepComplete, WM_CS)                 \
    X(fmi2GetRealOutputDerivatives, StepComplete | StepFailed | StepCanceled | Terminated | Error, WM_CS)   \
    X(fmi2GetStatus, STATUS_STATES, WM_CS)                                                                  \
    X(fmi2GetRealStatus, STATUS_STATES, WM_CS)                                                              \
    X(fmi2GetIntegerStatus, STATUS_STATES, WM_CS)                                                           \
    X(fmi2GetBooleanStatus, STATUS_STATES, WM_CS)                                                           \
    X(fmi2GetStringStatus, STATUS_STATES, WM_CS)

enum { FMI2_CALLS(WM_CALL_ID) N_CALLS };
static const WmCallRule calls[N_CALLS] = {FMI2_CALLS(WM_CALL_RULE)};

/* The core logs with its own statuses; they must mean the same as FMI 2.0's (a negative array size if not). */
typedef char status_values_match[(WM_OK == (int)fmi2OK && WM_WARNING == (int)fmi2Warning &&
                                  WM_ERROR == (int)fmi2Error) ? 1 : -1];

/* The core first, so that a pointer to it is a pointer to the Instance (and the fmi2Component). */
typedef struct {
    WmInstance core;
    fmi2CallbackFunctions cb;
} Instance;

/* The names of the states the core does not name (wmi_state_name). */
static const char *state_name(unsigned s) {
    switch (s) {
        case StepComplete: return "Step Complete";
        case StepFailed: return "Step Failed";
        case StepCanceled: return "Step Canceled";
        case Terminated: return "Terminated";
        case Error: return "Error";
    }
    return "unknown";
}

/* FMI 2.0's logger takes a printf format: the message goes through it with every '%' doubled.  context is the
 * instance's (or, before there is one, fmi2Instantiate's) fmi2CallbackFunctions. */
static void log_message(const void *context, const char *name, WmStatus status, const char *category,
                        const char *msg) {
    const fmi2CallbackFunctions *cb = (const fmi2CallbackFunctions *)context;
    if (!cb || !cb->logger) return;
    char escaped[2048];
    size_t j = 0;
    for (size_t i = 0; msg[i] && j + 2 < sizeof escaped; i++) {
        if (msg[i] == '%') escaped[j++] = '%';
        escaped[j++] = msg[i];
    }
    escaped[j] = '\0';
    cb->logger(cb->componentEnvironment, name ? name : "", (fmi2Status)status, category, escaped);
}

/* FMU states live in the environment's memory, as every allocation of an FMI 2.0 FMU does. */
static void *allocate(WmInstance *c, size_t size) { return ((Instance *)c)->cb.allocateMemory(1, size); }
static void release(WmInstance *c, void *p) { ((Instance *)c)->cb.freeMemory(p); }

static const WmLayer fmi2_layer = {
    log_message,
    state_name,
    Error,
    {0, /* Model Exchange */ Instantiated | InitializationMode | EventMode | ContinuousTimeMode | Terminated | Error,
     /* Co-Simulation */ Instantiated | InitializationMode | StepComplete | StepFailed | StepCanceled | Terminated |
         Error,
     0},
    0x574d5332u, /* "WMS2" */
    14695981039346656037ULL,
    allocate,
    release,
};

/* The entry of every function that takes an instance: its row of the state machine. */
#define BEGIN(function)                          \
    WmInstance *c = (WmInstance *)component;     \
    if (!c) return fmi2Error;                    \
    if (!wmi_allowed(c, &calls[F_##function])) return fmi2Error

#define REQUIRE(cond, ...) \
    if (!(cond)) return (wmi_fail(c, __VA_ARGS__), fmi2Error)

/* A core step's outcome as the FMI 2.0 status. */
#define STATUS(ok) ((ok) ? fmi2OK : fmi2Error)

/* ---------------------------------------------------------------- common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)visible;
    if (!functions) return NULL;
#define REJECT(...)                                                                               \
    do {                                                                                          \
        wmi_log_without_instance(&fmi2_layer, functions, instanceName, WM_ERROR, __VA_ARGS__); \
        return NULL;                                                                              \
    } while (0)
    if (!functions->allocateMemory || !functions->freeMemory) {
        REJECT("fmi2Instantiate: the callback functions allocateMemory and freeMemory are required");
    }
    if (!wmi_has_visible_character(instanceName))
        REJECT("fmi2Instantiate: instanceName must be non-empty, with a character that is not white space");
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation)
        REJECT("fmi2Instantiate: unknown fmuType %d", (int)fmuType);
    char guid[WM_GUID_SIZE];
    wm_guid(guid);
    if (!fmuGUID || strcmp(fmuGUID, guid) != 0)
        REJECT("fmi2Instantiate: GUID '%s' does not match this FMU's '%s'", fmuGUID ? fmuGUID : "(null)", guid);
    Instance *instance = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    const size_t len = strlen(instanceName);
    char *name = instance ? (char *)functions->allocateMemory(len + 1, 1) : NULL;
    if (!name) {
        if (instance) functions->freeMemory(instance);
        REJECT("fmi2Instantiate: out of memory");
    }
#undef REJECT
    memcpy(name, instanceName, len + 1);
    memset(instance, 0, sizeof *instance);
    instance->cb = *functions;
    WmInstance *c = &instance->core;
    wmi_init(c, &fmi2_layer, &instance->cb, name, fmuType == fmi2ModelExchange ? WM_ME : WM_CS, loggingOn);
    /* The FMU has no resources and never reads the location, so a bad one is only a warning; FMI 2.0 (2.1.5)
     * asks for a URI ("file:///..."), and NULL or empty says there are none. */
    if (fmuResourceLocation && fmuResourceLocation[0] && strncmp(fmuResourceLocation, "file:", 5) != 0)
        wmi_log(c, WM_LOG_WARNING, WM_WARNING,
                "fmi2Instantiate: fmuResourceLocation '%.200s' is not a file: URI; the FMU has no resources and "
                "does not read it", fmuResourceLocation);
    return instance;
}


void fmi2FreeInstance(fmi2Component component) {
    Instance *instance = (Instance *)component;
    if (!instance) return;
    wmi_log(&instance->core, WM_LOG_CALLS, WM_OK, "fmi2FreeInstance");
    wmi_free_all_states(&instance->core);
    const fmi2CallbackFreeMemory free_memory = instance->cb.freeMemory;
    free_memory(instance->core.name);
    free_memory(instance);
}

fmi2Status fmi2SetDebugLogging(fmi2Component component, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    BEGIN(fmi2SetDebugLogging);
    /* INT_MAX: FMI 2.0's message has always quoted the whole name. */
    return STATUS(wmi_set_debug_logging(c, "fmi2SetDebugLogging", loggingOn, nCategories, categories, INT_MAX));
}

fmi2Status fmi2SetupExperiment(fmi2Component component, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    BEGIN(fmi2SetupExperiment);
    if (!wmi_check_experiment(c, "fmi2SetupExperiment", toleranceDefined, tolerance, startTime, stopTimeDefined,
                              stopTime))
        return fmi2Error;
    wmi_set_experiment(c, startTime, stopTimeDefined, stopTime);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component component) {
    BEGIN(fmi2EnterInitializationMode);
    if (!wmi_check_parameters(c, "fmi2EnterInitializationMode")) return fmi2Error;
    c->state = InitializationMode;
    c->initial_stale = true;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component component) {
    BEGIN(fmi2ExitInitializationMode);
    if (!wmi_exit_initialization(c, "fmi2ExitInitializationMode")) return fmi2Error;
    c->state = c->type == WM_ME ? EventMode : StepComplete;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component component) {
    BEGIN(fmi2Terminate);
    c->state = Terminated;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component component) {
    BEGIN(fmi2Reset);
    wmi_reset(c);
    return fmi2OK;
}

/* ---------------------------------------------------------------- getting and setting values */

#define CHECK_ARRAYS(function, nvr, values)                                                              \
    REQUIRE((nvr) == 0 || (vr && (values)), "%s: vr or value is NULL with nvr = %zu", function, (nvr))

fmi2Status fmi2GetReal(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    BEGIN(fmi2GetReal);
    CHECK_ARRAYS("fmi2GetReal", nvr, value);
    wmi_refresh(c);
    for (size_t i = 0; i < nvr; i++) {
        const double *p = wmi_real_ptr(&c->model, vr[i]);
        REQUIRE(p, "fmi2GetReal: %u is not the value reference of a Real", (unsigned)vr[i]);
        if (!wmi_finite_result(c, "fmi2GetReal", wm_name_of[vr[i]], *p)) return fmi2Error;
        value[i] = *p;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    BEGIN(fmi2GetBoolean);
    CHECK_ARRAYS("fmi2GetBoolean", nvr, value);
    wmi_refresh(c);
    for (size_t i = 0; i < nvr; i++) {
        const bool *p = wmi_boolean_ptr(&c->model, vr[i]);
        REQUIRE(p, "fmi2GetBoolean: %u is not the value reference of a Boolean", (unsigned)vr[i]);
        value[i] = *p ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    BEGIN(fmi2GetInteger);
    CHECK_ARRAYS("fmi2GetInteger", nvr, value);
    REQUIRE(nvr == 0, "fmi2GetInteger: %u is not the value reference of an Integer (the FMU has none)",
            (unsigned)vr[0]);
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    BEGIN(fmi2GetString);
    CHECK_ARRAYS("fmi2GetString", nvr, value);
    REQUIRE(nvr == 0, "fmi2GetString: %u is not the value reference of a String (the FMU has none)",
            (unsigned)vr[0]);
    return fmi2OK;
}

/* The value reference of FMI 2.0 is the row of the variables table. */
fmi2Status fmi2SetReal(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    BEGIN(fmi2SetReal);
    CHECK_ARRAYS("fmi2SetReal", nvr, value);
    /* Check every value first so that a rejected call changes nothing. */
    bool parameter_set = false;
    for (size_t i = 0; i < nvr; i++) {
        REQUIRE(wmi_real_ptr(&c->model, vr[i]), "fmi2SetReal: %u is not the value reference of a Real",
                (unsigned)vr[i]);
        if (!wmi_settable(c, "fmi2SetReal", vr[i])) return fmi2Error;
        REQUIRE(isfinite(value[i]), "fmi2SetReal: %s = %g is not a finite number", wm_name_of[vr[i]], value[i]);
        parameter_set |= wm_causality_of[vr[i]] == C_parameter;
    }
    for (size_t i = 0; i < nvr; i++) *wmi_real_ptr(&c->model, vr[i]) = value[i];
    return STATUS(wmi_reals_set(c, "fmi2SetReal", parameter_set));
}

fmi2Status fmi2SetBoolean(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    BEGIN(fmi2SetBoolean);
    CHECK_ARRAYS("fmi2SetBoolean", nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        REQUIRE(wmi_boolean_ptr(&c->model, vr[i]), "fmi2SetBoolean: %u is not the value reference of a Boolean",
                (unsigned)vr[i]);
        if (!wmi_settable(c, "fmi2SetBoolean", vr[i])) return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    BEGIN(fmi2SetInteger);
    CHECK_ARRAYS("fmi2SetInteger", nvr, value);
    REQUIRE(nvr == 0, "fmi2SetInteger: %u is not the value reference of an Integer (the FMU has none)",
            (unsigned)vr[0]);
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    BEGIN(fmi2SetString);
    CHECK_ARRAYS("fmi2SetString", nvr, value);
    REQUIRE(nvr == 0, "fmi2SetString: %u is not the value reference of a String (the FMU has none)",
            (unsigned)vr[0]);
    return fmi2OK;
}

/* ---------------------------------------------------------------- FMU state
 * The format, its checks and the restore are the core's (instance.c); here are FMI 2.0's arguments. */

fmi2Status fmi2GetFMUstate(fmi2Component component, fmi2FMUstate *FMUstate) {
    BEGIN(fmi2GetFMUstate);
    REQUIRE(FMUstate, "fmi2GetFMUstate: FMUstate is NULL");
    return STATUS(wmi_get_state(c, "fmi2GetFMUstate", FMUstate));
}

fmi2Status fmi2SetFMUstate(fmi2Component component, fmi2FMUstate FMUstate) {
    BEGIN(fmi2SetFMUstate);
    REQUIRE(FMUstate, "fmi2SetFMUstate: FMUstate is NULL");
    return STATUS(wmi_set_state(c, "fmi2SetFMUstate", FMUstate));
}

fmi2Status fmi2FreeFMUstate(fmi2Component component, fmi2FMUstate *FMUstate) {
    BEGIN(fmi2FreeFMUstate);
    wmi_free_state(c, FMUstate);
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component component, fmi2FMUstate FMUstate, size_t *size) {
    BEGIN(fmi2SerializedFMUstateSize);
    REQUIRE(FMUstate && size, "fmi2SerializedFMUstateSize: FMUstate or size is NULL");
    *size = wmi_state_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component component, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    BEGIN(fmi2SerializeFMUstate);
    REQUIRE(FMUstate && serializedState, "fmi2SerializeFMUstate: FMUstate or serializedState is NULL");
    return STATUS(wmi_serialize_state(c, "fmi2SerializeFMUstate", FMUstate, serializedState, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component component, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    BEGIN(fmi2DeSerializeFMUstate);
    REQUIRE(serializedState && FMUstate, "fmi2DeSerializeFMUstate: serializedState or FMUstate is NULL");
    return STATUS(wmi_deserialize_state(c, "fmi2DeSerializeFMUstate", serializedState, size, FMUstate));
}

/* ---------------------------------------------------------------- directional derivatives */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component component, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    BEGIN(fmi2GetDirectionalDerivative);
    REQUIRE((nUnknown == 0 || (vUnknown_ref && dvUnknown)) && (nKnown == 0 || (vKnown_ref && dvKnown)),
            "fmi2GetDirectionalDerivative: an array argument is NULL");
    /* A value reference of FMI 2.0 is a row of the table. */
    WmModel seed, tangent;
    memset(&seed, 0, sizeof seed);
    for (size_t i = 0; i < nKnown; i++) {
        const fmi2ValueReference vr = vKnown_ref[i];
        REQUIRE(wmi_known_row(vr), "fmi2GetDirectionalDerivative: %u is not an input or a state", (unsigned)vr);
        REQUIRE(isfinite(dvKnown[i]), "fmi2GetDirectionalDerivative: seed %g of %s is not a finite number",
                dvKnown[i], wm_name_of[vr]);
        *wmi_real_ptr(&seed, vr) += dvKnown[i];
    }
    wmi_refresh(c);
    wmi_tangent(c, &seed, &tangent);
    for (size_t i = 0; i < nUnknown; i++) {
        const fmi2ValueReference vr = vUnknown_ref[i];
        REQUIRE(wmi_unknown_row(vr), "fmi2GetDirectionalDerivative: %u is not an output, a state or a derivative",
                (unsigned)vr);
        dvUnknown[i] = *wmi_real_ptr(&tangent, vr);
        if (!wmi_finite_result(c, "fmi2GetDirectionalDerivative", wm_name_of[vr], dvUnknown[i])) return fmi2Error;
    }
    return fmi2OK;
}

/* ---------------------------------------------------------------- Model Exchange */

fmi2Status fmi2EnterEventMode(fmi2Component component) {
    BEGIN(fmi2EnterEventMode);
    c->state = EventMode;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component component, fmi2EventInfo *eventInfo) {
    BEGIN(fmi2NewDiscreteStates);
    REQUIRE(eventInfo, "fmi2NewDiscreteStates: eventInfo is NULL");
    wmi_update_discrete_states(c);
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component component) {
    BEGIN(fmi2EnterContinuousTimeMode);
    c->state = ContinuousTimeMode;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component component, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN(fmi2CompletedIntegratorStep);
    REQUIRE(enterEventMode && terminateSimulation,
            "fmi2CompletedIntegratorStep: enterEventMode or terminateSimulation is NULL");
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component component, fmi2Real time) {
    BEGIN(fmi2SetTime);
    REQUIRE(isfinite(time), "fmi2SetTime: time %g is not a finite number", time);
    c->model.time = time;
    return fmi2OK;
}

#define CHECK_NX(function, array, n, expected)                                                                 \
    REQUIRE(array, "%s: the array is NULL", function);                                                         \
    if (!wmi_check_count(c, function, n, expected)) return fmi2Error

fmi2Status fmi2SetContinuousStates(fmi2Component component, const fmi2Real x[], size_t nx) {
    BEGIN(fmi2SetContinuousStates);
    CHECK_NX("fmi2SetContinuousStates", x, nx, WM_NX);
    return STATUS(wmi_set_continuous_states(c, "fmi2SetContinuousStates", x, nx));
}

fmi2Status fmi2GetDerivatives(fmi2Component component, fmi2Real derivatives[], size_t nx) {
    BEGIN(fmi2GetDerivatives);
    CHECK_NX("fmi2GetDerivatives", derivatives, nx, WM_NX);
    return STATUS(wmi_get_derivatives(c, "fmi2GetDerivatives", derivatives));
}

fmi2Status fmi2GetEventIndicators(fmi2Component component, fmi2Real eventIndicators[], size_t ni) {
    BEGIN(fmi2GetEventIndicators);
    CHECK_NX("fmi2GetEventIndicators", eventIndicators, ni, WM_NZ);
    wmi_get_event_indicators(c, eventIndicators);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component component, fmi2Real x[], size_t nx) {
    BEGIN(fmi2GetContinuousStates);
    CHECK_NX("fmi2GetContinuousStates", x, nx, WM_NX);
    wmi_get_continuous_states(c, x);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component component, fmi2Real x_nominal[], size_t nx) {
    BEGIN(fmi2GetNominalsOfContinuousStates);
    CHECK_NX("fmi2GetNominalsOfContinuousStates", x_nominal, nx, WM_NX);
    wmi_get_nominals(x_nominal);
    return fmi2OK;
}

/* ---------------------------------------------------------------- Co-Simulation */

fmi2Status fmi2DoStep(fmi2Component component, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    BEGIN(fmi2DoStep);
    return STATUS(wmi_do_step(c, "fmi2DoStep", currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component component) {
    BEGIN(fmi2CancelStep);
    return fmi2OK;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr;
    (void)order;
    (void)value;
    BEGIN(fmi2SetRealInputDerivatives);
    REQUIRE(nvr == 0, "fmi2SetRealInputDerivatives: the FMU does not interpolate inputs (canInterpolateInputs=false)");
    return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr;
    (void)order;
    (void)value;
    BEGIN(fmi2GetRealOutputDerivatives);
    REQUIRE(nvr == 0, "fmi2GetRealOutputDerivatives: the FMU gives no output derivatives (maxOutputDerivativeOrder=0)");
    return fmi2OK;
}

fmi2Status fmi2GetStatus(fmi2Component component, const fmi2StatusKind s, fmi2Status *value) {
    BEGIN(fmi2GetStatus);
    REQUIRE(value, "fmi2GetStatus: value is NULL");
    (void)s; /* only fmi2DoStepStatus is defined for fmi2Status, and it needs a pending step */
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component component, const fmi2StatusKind s, fmi2Real *value) {
    BEGIN(fmi2GetRealStatus);
    REQUIRE(value, "fmi2GetRealStatus: value is NULL");
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = c->model.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component component, const fmi2StatusKind s, fmi2Integer *value) {
    BEGIN(fmi2GetIntegerStatus);
    REQUIRE(value, "fmi2GetIntegerStatus: value is NULL");
    (void)s;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component component, const fmi2StatusKind s, fmi2Boolean *value) {
    BEGIN(fmi2GetBooleanStatus);
    REQUIRE(value, "fmi2GetBooleanStatus: value is NULL");
    if (s != fmi2Terminated) return fmi2Discard;
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component component, const fmi2StatusKind s, fmi2String *value) {
    BEGIN(fmi2GetStringStatus);
    REQUIRE(value, "fmi2GetStringStatus: value is NULL");
    (void)s;
    return fmi2Discard;
}
