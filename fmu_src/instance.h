/* The version-independent core of an FMU instance, shared by the FMI 2.0 layer (fmi2.c) and the FMI 3.0 layer
 * (fmi3.c): machine state, logging, the error state, the variables table as pointers into WmModel, the FMU-state
 * format, parameter checks and the steps of the call sequences that both standards take alike.  What the two
 * standards do differently (their logger callbacks, memory, state names and the states only one of them has) each
 * layer describes once in a WmLayer, so no line of logic is written twice.  Every function that can reject a call
 * logs the message, puts the instance into the error state and returns false; the layer turns that into its own
 * fmi2Error or fmi3Error. */
#ifndef WALLMO_INSTANCE_H
#define WALLMO_INSTANCE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "model.h"
#include "variables.h"

/* The machine states both standards have, with the same bit in both layers; a layer numbers its own states from
 * WM_FIRST_LAYER_STATE on.  The bits go into serialised FMU states, so they must not be renumbered. */
enum {
    WM_INSTANTIATED = 1 << 0,
    WM_INITIALIZATION_MODE = 1 << 1,
    WM_EVENT_MODE = 1 << 2,
    WM_CONTINUOUS_TIME_MODE = 1 << 3,
    WM_STEP_MODE = 1 << 4, /* FMI 2.0 Step Complete, FMI 3.0 Step Mode: where doStep may be called */
    WM_FIRST_LAYER_STATE = 1 << 5
};
/* Where parameters may still be half-set: they are checked when initialisation ends. */
#define WM_BEFORE_INITIALIZED (WM_INSTANTIATED | WM_INITIALIZATION_MODE)

/* Interface types of an instance, and the mask of both for functions common to them. */
enum { WM_ME = 1, WM_CS = 2, WM_BOTH = WM_ME | WM_CS };

typedef enum { WM_LOG_EVENTS, WM_LOG_WARNING, WM_LOG_ERROR, WM_LOG_CALLS, WM_N_LOG_CATEGORIES } WmLogCategory;
extern const char *const wm_log_category_names[WM_N_LOG_CATEGORIES];

/* The statuses the core logs with; the values are those of fmi2Status and fmi3Status (both layers check). */
typedef enum { WM_OK = 0, WM_WARNING = 1, WM_ERROR = 3 } WmStatus;

/* Causality and variability of every row of the table, and its name. */
typedef enum { C_parameter, C_calculatedParameter, C_input, C_output, C_local, C_independent } WmCausality;
typedef enum { V_constant, V_fixed, V_tunable, V_discrete, V_continuous } WmVariability;
extern const unsigned char wm_causality_of[WM_N_VARIABLES];
extern const unsigned char wm_variability_of[WM_N_VARIABLES];
extern const char *const wm_name_of[WM_N_VARIABLES];

typedef struct WmLayer WmLayer;
typedef struct WmStateNode WmStateNode;

typedef struct {
    WmModel model;
    const WmLayer *layer;
    const void *log_context; /* the layer's logger callback and its environment, handed to layer->log */
    char *name;
    int type;       /* WM_ME or WM_CS */
    unsigned state; /* one machine-state bit */
    bool log_on[WM_N_LOG_CATEGORIES];
    bool outputs_stale; /* inputs, states or time changed since model.out was computed */
    bool initial_stale; /* a parameter changed before or during initialisation */
    bool stop_time_defined;
    double stop_time;
    bool logged_saturated[WM_NQ], logged_at_limit[WM_NQ];
    WmStateNode *states; /* the FMU states this instance made that are not freed yet */
} WmInstance;

/* What one standard does its own way.  A layer's instance struct starts with its WmInstance, so the core's
 * pointer is the layer's too (allocate and release reach the layer's callbacks through it). */
struct WmLayer {
    /* Hand a formatted message to the standard's logger; context is log_context (or, before there is an
     * instance, what the layer passes to wmi_log_without_instance), name NULL before there is one. */
    void (*log)(const void *context, const char *name, WmStatus status, const char *category, const char *message);
    const char *(*state_name)(unsigned state); /* of WM_STEP_MODE and the layer's own states */
    unsigned error_state;
    unsigned restorable_states[WM_BOTH + 1]; /* by type: the machine states an FMU state of that type may hold */
    uint32_t state_magic;                    /* first bytes of a serialised FMU state */
    uint64_t checksum_basis;                 /* so that one layer's FMU states fail the other's checksum */
    void *(*allocate)(WmInstance *c, size_t size); /* memory of FMU states */
    void (*release)(WmInstance *c, void *p);
};

/* ---------------------------------------------------------------- logging and the error state */

/* Log through the layer when the category is on. */
void wmi_log(WmInstance *c, WmLogCategory category, WmStatus status, const char *fmt, ...);
/* Log an error whatever the debug-logging categories say (both standards promise a message with every error)
 * and enter the error state; returns false. */
bool wmi_fail(WmInstance *c, const char *fmt, ...);
/* Log an error or a warning when there is no instance yet (instantiation refused). */
void wmi_log_without_instance(const WmLayer *layer, const void *log_context, const char *name, WmStatus status,
                              const char *fmt, ...);
/* Where one FMI function may be called: the machine states and the interface types that have it.  A layer lists
 * its functions once, X(FUNCTION, STATES, TYPES), and makes of the list an enum F_<FUNCTION> (WM_CALL_ID) and its
 * table of rules indexed by it (WM_CALL_RULE), so that its whole state machine is in one place. */
typedef struct {
    const char *function;
    unsigned states;
    int types;
} WmCallRule;
#define WM_CALL_ID(FUNCTION, STATES, TYPES) F_##FUNCTION,
#define WM_CALL_RULE(FUNCTION, STATES, TYPES) [F_##FUNCTION] = {#FUNCTION, STATES, TYPES},
/* Whether the instance's interface type and machine state allow the call; logs it (logCalls) or fails naming the
 * function and the state.  Every function of a layer that takes an instance calls it first. */
bool wmi_allowed(WmInstance *c, const WmCallRule *rule);

/* ---------------------------------------------------------------- instantiation */

/* Whether an instance name has a character that is not white space (both standards require one). */
bool wmi_has_visible_character(const char *s);
/* Set up a zeroed instance: Instantiated, start values, errors and warnings logged, the rest as loggingOn. */
void wmi_init(WmInstance *c, const WmLayer *layer, const void *log_context, char *name, int type, bool logging_on);
/* Debug logging on or off for all categories (n == 0) or the named ones; unknown names fail and change nothing.
 * A rejected name is quoted up to name_limit characters (each layer keeps the limit its messages always had). */
bool wmi_set_debug_logging(WmInstance *c, const char *function, bool logging_on, size_t n,
                           const char *const categories[], int name_limit);

/* ---------------------------------------------------------------- the variables table */

/* Where the Real (Boolean) of a row lives in m; NULL if the row is none. */
double *wmi_real_ptr(WmModel *m, unsigned row);
bool *wmi_boolean_ptr(WmModel *m, unsigned row);
/* Whether the row may be set in the instance's state: inputs always (the layers limit the states), parameters
 * before initialisation ends and tunable ones also in Event and Step Mode; else fails. */
bool wmi_settable(WmInstance *c, const char *function, unsigned row);
/* After Reals were stored: outputs stale, and changed parameters recalculated and checked (or left for
 * initialisation when it has not ended). */
bool wmi_reals_set(WmInstance *c, const char *function, bool parameter_set);

/* ---------------------------------------------------------------- the call sequence */

/* Bring model.out (and, before initialisation is done, the states) up to date with what was set. */
void wmi_refresh(WmInstance *c);
/* wm_check_parameters, failing with its message. */
bool wmi_check_parameters(WmInstance *c, const char *function);
/* Log (logEvents) every joint whose actuator bound or end stop flag changed since the last call. */
void wmi_log_flag_changes(WmInstance *c);
/* The checks of the experiment's tolerance, start and stop time; then storing start and stop time. */
bool wmi_check_experiment(WmInstance *c, const char *function, bool tolerance_defined, double tolerance,
                          double start_time, bool stop_time_defined, double stop_time);
void wmi_set_experiment(WmInstance *c, double start_time, bool stop_time_defined, double stop_time);
/* The work of exitInitializationMode before the layer picks the next state. */
bool wmi_exit_initialization(WmInstance *c, const char *function);
/* Back to Instantiated with the start values. */
void wmi_reset(WmInstance *c);
/* The name of a machine state in the instance's standard. */
const char *wmi_state_name(const WmInstance *c, unsigned state);
/* Whether an array of n values has the expected length (the layer checks the pointer by its own rules). */
bool wmi_check_count(WmInstance *c, const char *function, size_t n, int expected);
/* Whether a result handed to the importer is a finite number (or the instance is in the error state, where values
 * are for diagnosis); else fails naming it (name = v). */
bool wmi_finite_result(WmInstance *c, const char *function, const char *name, double v);
/* Model Exchange, in Event Mode: switch the end-stop and bound sides the indicators call for (wm_update_modes) and
 * log the flags that changed. */
void wmi_update_discrete_states(WmInstance *c);
/* Model Exchange: the arrays of WM_NX (WM_NZ) values that the getters fill, at the current point. */
bool wmi_get_derivatives(WmInstance *c, const char *function, double dx[]);
void wmi_get_event_indicators(WmInstance *c, double z[]);
void wmi_get_continuous_states(WmInstance *c, double x[]);
void wmi_get_nominals(double x_nominal[]);
/* x (nx == WM_NX, checked by the layer) as the new continuous states, each a finite number. */
bool wmi_set_continuous_states(WmInstance *c, const char *function, const double x[], size_t nx);
/* One communication step from current_point (the FMU's time) over h; the model's time is the step's end after
 * success. */
bool wmi_do_step(WmInstance *c, const char *function, double current_point, double h);

/* ---------------------------------------------------------------- directional derivatives
 * Seeds and tangents live in a WmModel laid out like the real one, so the table's field of each row finds them. */

/* The rows a derivative may be taken with respect to (inputs and states) and of (outputs, states, derivatives). */
bool wmi_known_row(unsigned row);
bool wmi_unknown_row(unsigned row);
/* The tangent of every unknown for the seeds in `seed` (zero but at known rows), at the current point, which the
 * caller has refreshed: outputs from wm_tangent, the states' own tangents their seeds. */
void wmi_tangent(const WmInstance *c, const WmModel *seed, WmModel *tangent);

/* ---------------------------------------------------------------- FMU states
 * An FMU state is its serialised bytes, so one format serves get/set and (de)serialisation.  The layer checks its
 * own pointer arguments; these do the rest. */

size_t wmi_state_size(void);
/* Capture into *state, allocating it when NULL. */
bool wmi_get_state(WmInstance *c, const char *function, void **state);
/* Restore a captured state after checking it. */
bool wmi_set_state(WmInstance *c, const char *function, const void *state);
void wmi_free_state(WmInstance *c, void **state);
/* At FreeInstance: every FMU state of the instance that the importer did not free. */
void wmi_free_all_states(WmInstance *c);
bool wmi_serialize_state(WmInstance *c, const char *function, const void *state, void *bytes, size_t size);
/* Check the bytes and copy them into *state, allocating it when NULL. */
bool wmi_deserialize_state(WmInstance *c, const char *function, const void *bytes, size_t size, void **state);

#endif
