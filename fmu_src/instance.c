/* The version-independent instance core (instance.h): one copy of what the FMI 2.0 and FMI 3.0 layers do alike. */
#include "instance.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

const char *const wm_log_category_names[WM_N_LOG_CATEGORIES] = {"logEvents", "logStatusWarning", "logStatusError",
                                                                "logCalls"};

#define WM_CAUSALITY(ID, NAME, CAUSALITY, ...) C_##CAUSALITY,
#define WM_VARIABILITY(ID, NAME, CAUSALITY, VARIABILITY, ...) V_##VARIABILITY,
#define WM_NAME(ID, NAME, ...) NAME,
const unsigned char wm_causality_of[WM_N_VARIABLES] = {WM_REALS(WM_CAUSALITY) WM_BOOLEANS(WM_CAUSALITY)};
const unsigned char wm_variability_of[WM_N_VARIABLES] = {WM_REALS(WM_VARIABILITY) WM_BOOLEANS(WM_VARIABILITY)};
const char *const wm_name_of[WM_N_VARIABLES] = {WM_REALS(WM_NAME) WM_BOOLEANS(WM_NAME)};
#undef WM_CAUSALITY
#undef WM_VARIABILITY
#undef WM_NAME

/* ---------------------------------------------------------------- logging and the error state */

/* Format here, once; what the standard's logger wants done to the text (FMI 2.0 doubles every '%', FMI 3.0 puts
 * the instance name in front) is the layer's log function. */
static void vlog(const WmLayer *layer, const void *context, const char *name, WmStatus status, const char *category,
                 const char *fmt, va_list ap) {
    char msg[1024];
    vsnprintf(msg, sizeof msg, fmt, ap);
    layer->log(context, name, status, category, msg);
}

void wmi_log(WmInstance *c, WmLogCategory category, WmStatus status, const char *fmt, ...) {
    if (!c->log_on[category]) return;
    va_list ap;
    va_start(ap, fmt);
    vlog(c->layer, c->log_context, c->name, status, wm_log_category_names[category], fmt, ap);
    va_end(ap);
}

bool wmi_fail(WmInstance *c, const char *fmt, ...) {
    c->state = c->layer->error_state;
    va_list ap;
    va_start(ap, fmt);
    vlog(c->layer, c->log_context, c->name, WM_ERROR, wm_log_category_names[WM_LOG_ERROR], fmt, ap);
    va_end(ap);
    return false;
}

void wmi_log_without_instance(const WmLayer *layer, const void *log_context, const char *name, WmStatus status,
                              const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(layer, log_context, name, status, wm_log_category_names[status == WM_WARNING ? WM_LOG_WARNING : WM_LOG_ERROR],
         fmt, ap);
    va_end(ap);
}

const char *wmi_state_name(const WmInstance *c, unsigned state) {
    switch (state) {
        case WM_INSTANTIATED: return "Instantiated";
        case WM_INITIALIZATION_MODE: return "Initialization Mode";
        case WM_EVENT_MODE: return "Event Mode";
        case WM_CONTINUOUS_TIME_MODE: return "Continuous-Time Mode";
        default: return c->layer->state_name(state);
    }
}

static const char *type_name(int type) { return type == WM_ME ? "Model Exchange" : "Co-Simulation"; }

bool wmi_allowed(WmInstance *c, const WmCallRule *rule) {
    if (!(c->type & rule->types))
        return wmi_fail(c, "%s: not a function of %s", rule->function, type_name(c->type));
    if (!(c->state & rule->states))
        return wmi_fail(c, "%s: not allowed in state %s", rule->function, wmi_state_name(c, c->state));
    wmi_log(c, WM_LOG_CALLS, WM_OK, "%s", rule->function);
    return true;
}

/* ---------------------------------------------------------------- instantiation */

bool wmi_has_visible_character(const char *s) {
    if (!s) return false;
    for (; *s; s++)
        if (*s != ' ' && *s != '\t' && *s != '\n' && *s != '\r' && *s != '\v' && *s != '\f') return true;
    return false;
}

void wmi_init(WmInstance *c, const WmLayer *layer, const void *log_context, char *name, int type, bool logging_on) {
    c->layer = layer;
    c->log_context = log_context;
    c->name = name;
    c->type = type;
    c->state = WM_INSTANTIATED;
    for (int i = 0; i < WM_N_LOG_CATEGORIES; i++)
        c->log_on[i] = logging_on || i == WM_LOG_ERROR || i == WM_LOG_WARNING;
    wm_set_defaults(&c->model);
    c->model.hold_modes = type == WM_ME;
    c->initial_stale = true;
}

bool wmi_set_debug_logging(WmInstance *c, const char *function, bool logging_on, size_t n,
                           const char *const categories[], int name_limit) {
    if (n != 0 && !categories) return wmi_fail(c, "%s: categories is NULL but nCategories = %zu", function, n);
    /* Into a copy first, so that a rejected call changes nothing. */
    bool on[WM_N_LOG_CATEGORIES];
    memcpy(on, c->log_on, sizeof on);
    if (n == 0)
        for (int k = 0; k < WM_N_LOG_CATEGORIES; k++) on[k] = logging_on;
    for (size_t i = 0; i < n; i++) {
        if (!categories[i]) return wmi_fail(c, "%s: category %zu is NULL", function, i);
        int k = 0;
        while (k < WM_N_LOG_CATEGORIES && strcmp(categories[i], wm_log_category_names[k]) != 0) k++;
        if (k == WM_N_LOG_CATEGORIES)
            return wmi_fail(c, "%s: unknown log category '%.*s'", function, name_limit, categories[i]);
        on[k] = logging_on;
    }
    memcpy(c->log_on, on, sizeof on);
    return true;
}

/* ---------------------------------------------------------------- the variables table */

double *wmi_real_ptr(WmModel *m, unsigned row) {
    switch (row) {
#define WM_REAL_CASE(ID, NAME, CAUSALITY, VARIABILITY, INITIAL, START, MIN, MAX, INTERVAL, UNIT, FIELD, ...) \
    case ID: return &m->FIELD;
        WM_REALS(WM_REAL_CASE)
#undef WM_REAL_CASE
        default: return NULL;
    }
}

bool *wmi_boolean_ptr(WmModel *m, unsigned row) {
    switch (row) {
#define WM_BOOLEAN_CASE(ID, NAME, CAUSALITY, VARIABILITY, INITIAL, START, MIN, MAX, INTERVAL, UNIT, FIELD, ...) \
    case ID: return &m->FIELD;
        WM_BOOLEANS(WM_BOOLEAN_CASE)
#undef WM_BOOLEAN_CASE
        default: return NULL;
    }
}

bool wmi_settable(WmInstance *c, const char *function, unsigned row) {
    switch (wm_causality_of[row]) {
        case C_input: return true;
        case C_parameter:
            if (c->state & WM_BEFORE_INITIALIZED) return true;
            if (wm_variability_of[row] == V_tunable && (c->state & (WM_EVENT_MODE | WM_STEP_MODE))) return true;
            return wmi_fail(c,
                            "%s: %s is a fixed parameter and cannot be set in state %s (only before initialisation "
                            "ends)",
                            function, wm_name_of[row], wmi_state_name(c, c->state));
        default:
            return wmi_fail(c, "%s: %s is not an input or a parameter and cannot be set", function, wm_name_of[row]);
    }
}

bool wmi_reals_set(WmInstance *c, const char *function, bool parameter_set) {
    c->outputs_stale = true;
    if (!parameter_set) return true;
    if (c->state & WM_BEFORE_INITIALIZED) {
        c->initial_stale = true;
        return true;
    }
    wm_calculate_parameters(&c->model);
    return wmi_check_parameters(c, function);
}

/* ---------------------------------------------------------------- the call sequence */

void wmi_refresh(WmInstance *c) {
    if (c->initial_stale) {
        wm_initialize(&c->model);
        c->initial_stale = false;
        c->outputs_stale = false;
    } else if (c->outputs_stale) {
        wm_update_outputs(&c->model);
        c->outputs_stale = false;
    }
}

bool wmi_check_parameters(WmInstance *c, const char *function) {
    char msg[256];
    if (wm_check_parameters(&c->model, msg, sizeof msg)) return true;
    return wmi_fail(c, "%s: invalid parameter: %s", function, msg);
}

/* The flags as they are now become the ones the next change is measured against. */
static void remember_flags(WmInstance *c) {
    for (int i = 0; i < WM_NQ; i++) {
        c->logged_saturated[i] = c->model.out.saturated[i];
        c->logged_at_limit[i] = c->model.out.at_limit[i];
    }
}

void wmi_log_flag_changes(WmInstance *c) {
    if (!c->log_on[WM_LOG_EVENTS]) return;
    wmi_refresh(c);
    for (int i = 0; i < WM_NQ; i++) {
        if (c->model.out.saturated[i] != c->logged_saturated[i])
            wmi_log(c, WM_LOG_EVENTS, WM_OK, "t = %.9g: joint %d %s its actuator bound", c->model.time, i + 1,
                    c->model.out.saturated[i] ? "reached" : "left");
        if (c->model.out.at_limit[i] != c->logged_at_limit[i])
            wmi_log(c, WM_LOG_EVENTS, WM_OK, "t = %.9g: joint %d %s its end stop", c->model.time, i + 1,
                    c->model.out.at_limit[i] ? "entered" : "left");
    }
    remember_flags(c);
}

bool wmi_check_experiment(WmInstance *c, const char *function, bool tolerance_defined, double tolerance,
                          double start_time, bool stop_time_defined, double stop_time) {
    if (tolerance_defined && !(isfinite(tolerance) && tolerance > 0.0))
        return wmi_fail(c, "%s: tolerance %g must be a positive number", function, tolerance);
    if (!isfinite(start_time)) return wmi_fail(c, "%s: startTime %g is not a finite number", function, start_time);
    if (stop_time_defined && !(isfinite(stop_time) && stop_time >= start_time))
        return wmi_fail(c, "%s: stopTime %g must be a number not before startTime %g", function, stop_time,
                        start_time);
    return true;
}

void wmi_set_experiment(WmInstance *c, double start_time, bool stop_time_defined, double stop_time) {
    c->model.time = start_time;
    c->stop_time_defined = stop_time_defined;
    c->stop_time = stop_time;
}

bool wmi_exit_initialization(WmInstance *c, const char *function) {
    if (!wmi_check_parameters(c, function)) return false;
    wmi_refresh(c);
    remember_flags(c);
    return true;
}

void wmi_reset(WmInstance *c) {
    wm_set_defaults(&c->model);
    c->model.hold_modes = c->type == WM_ME;
    c->state = WM_INSTANTIATED;
    c->initial_stale = true;
    c->stop_time_defined = false;
}

bool wmi_check_count(WmInstance *c, const char *function, size_t n, int expected) {
    if (n == (size_t)expected) return true;
    return wmi_fail(c, "%s: the FMU has %d, not %zu, of them", function, expected, n);
}

void wmi_update_discrete_states(WmInstance *c) {
    wmi_refresh(c);
    if (wm_update_modes(&c->model)) c->outputs_stale = true;
    wmi_log_flag_changes(c);
}

#define WM_DERIVATIVE_NAME(STATE, DERIVATIVE) DERIVATIVE,
static const char *const derivative_names[WM_NX] = {WM_STATES(WM_DERIVATIVE_NAME)};
#undef WM_DERIVATIVE_NAME

bool wmi_finite_result(WmInstance *c, const char *function, const char *name, double v) {
    /* In the error state the values are for diagnosis, after the error that made them was reported. */
    if (isfinite(v) || c->state == c->layer->error_state) return true;
    return wmi_fail(c,
                    "%s: %s = %g at t = %g is not a finite number: the states, inputs or seeds are beyond what the "
                    "arm's equations hold in double precision",
                    function, name, v, c->model.time);
}

bool wmi_get_derivatives(WmInstance *c, const char *function, double dx[]) {
    wmi_refresh(c);
    wm_derivatives(&c->model, c->model.x, dx);
    for (int i = 0; i < WM_NX; i++)
        if (!wmi_finite_result(c, function, derivative_names[i], dx[i])) return false;
    return true;
}

void wmi_get_event_indicators(WmInstance *c, double z[]) {
    wmi_refresh(c);
    wm_event_indicators(&c->model, z);
}

void wmi_get_continuous_states(WmInstance *c, double x[]) {
    wmi_refresh(c);
    memcpy(x, c->model.x, sizeof c->model.x);
}

/* The states are of order one (angles in rad, lengths in m and their rates). */
void wmi_get_nominals(double x_nominal[]) {
    for (int i = 0; i < WM_NX; i++) x_nominal[i] = 1.0;
}

bool wmi_set_continuous_states(WmInstance *c, const char *function, const double x[], size_t nx) {
    for (size_t i = 0; i < nx; i++)
        if (!isfinite(x[i])) return wmi_fail(c, "%s: x[%zu] = %g is not a finite number", function, i, x[i]);
    memcpy(c->model.x, x, sizeof c->model.x);
    c->outputs_stale = true;
    return true;
}

/* Substeps of one doStep beyond which the call is refused rather than left to run for minutes: a substep takes
 * 0.3 to 2 us of one core, so the longest doStep allowed takes at most a few seconds (README, "The FMUs"). */
#define MAX_SUBSTEPS 1.0e6

/* How far a time the importer passes may be from the FMU's: 1e-9 of |t|, for masters that add up their steps and
 * drift by rounding, but never more than a millionth of the step (so a step backwards is refused at any t) nor
 * less than 4 units in the last place of t (the rounding of t + h itself). */
static double time_slack(double t, double h) {
    const double ulp = nextafter(fabs(t), INFINITY) - fabs(t);
    return fmax(fmin(1e-9 * (1.0 + fabs(t)), 1e-6 * h), 4.0 * ulp);
}

bool wmi_do_step(WmInstance *c, const char *function, double current_point, double h) {
    WmModel *m = &c->model;
    if (!(isfinite(h) && h > 0.0))
        return wmi_fail(c, "%s: communicationStepSize %g must be a positive number", function, h);
    if (!(isfinite(current_point) && fabs(current_point - m->time) <= time_slack(m->time, h)))
        return wmi_fail(c, "%s: currentCommunicationPoint %.17g is not the FMU's time %.17g", function, current_point,
                        m->time);
    const double end = current_point + h;
    if (!(end > current_point))
        return wmi_fail(c, "%s: a step of %g s does not advance the time %.17g (below a double's resolution there)",
                        function, h, current_point);
    if (c->stop_time_defined && !(end <= c->stop_time + time_slack(c->stop_time, h)))
        return wmi_fail(c, "%s: the step to %.17g goes past the stop time %.17g", function, end, c->stop_time);
    if (!(wm_substeps(&m->p, h) <= MAX_SUBSTEPS))
        return wmi_fail(c,
                        "%s: a step of %g s takes more than %g substeps of h_int = %g s (%.3g); make smaller steps "
                        "or a larger h_int",
                        function, h, MAX_SUBSTEPS, m->p.h_int, wm_substeps(&m->p, h));
    wm_advance(m, h);
    m->time = end;
    wm_update_outputs(m);
    c->outputs_stale = false;
    for (int i = 0; i < WM_NX; i++)
        if (!isfinite(m->x[i]))
            return wmi_fail(c, "%s: the state diverged (x[%d] = %g at t = %g)", function, i, m->x[i], end);
    wmi_log_flag_changes(c);
    return true;
}

/* ---------------------------------------------------------------- directional derivatives */

bool wmi_known_row(unsigned row) {
    WmModel probe; /* only its addresses are used: whether the row's field is a state */
    const double *p = wmi_real_ptr(&probe, row);
    return p && (wm_causality_of[row] == C_input || (p >= probe.x && p < probe.x + WM_NX));
}

bool wmi_unknown_row(unsigned row) {
    return row < WM_N_REALS && (wm_causality_of[row] == C_output || wm_causality_of[row] == C_local);
}

void wmi_tangent(const WmInstance *c, const WmModel *seed, WmModel *tangent) {
    memset(tangent, 0, sizeof *tangent);
    wm_tangent(&c->model, seed->x, seed->tau_cmd, &tangent->out);
    memcpy(tangent->x, seed->x, sizeof tangent->x);
}

/* ---------------------------------------------------------------- FMU states
 * A header, the machine state, the interface type, the stop time and every Real of the table, with a checksum
 * that catches garbage given to deserialisation. */

typedef struct {
    uint32_t magic;
    uint32_t size;
    uint64_t checksum;
    uint32_t machine_state;
    uint32_t fmu_type;
    uint32_t stop_time_defined;
    uint32_t modes; /* Model Exchange's held sides (WmModel), 2 bits each: side + 1 */
    double stop_time;
    double reals[WM_N_REALS];
} SerializedState;

/* FNV-1a over everything after the checksum, from the layer's basis. */
static uint64_t checksum_of(const WmLayer *layer, const SerializedState *s) {
    const unsigned char *b = (const unsigned char *)&s->machine_state;
    const size_t n = sizeof *s - offsetof(SerializedState, machine_state);
    uint64_t h = layer->checksum_basis;
    for (size_t i = 0; i < n; i++) h = (h ^ b[i]) * 1099511628211ULL;
    return h;
}

static void capture(WmInstance *c, SerializedState *s) {
    memset(s, 0, sizeof *s);
    s->magic = c->layer->state_magic;
    s->size = (uint32_t)sizeof *s;
    s->machine_state = (uint32_t)c->state;
    s->fmu_type = (uint32_t)c->type;
    s->stop_time_defined = c->stop_time_defined ? 1u : 0u;
    s->stop_time = c->stop_time;
    for (int i = 0; i < WM_NQ; i++) {
        s->modes |= (uint32_t)(c->model.stop_mode[i] + 1) << (4 * i);
        s->modes |= (uint32_t)(c->model.bound_mode[i] + 1) << (4 * i + 2);
    }
    for (unsigned row = 0; row < WM_N_REALS; row++) s->reals[row] = *wmi_real_ptr(&c->model, row);
    s->checksum = checksum_of(c->layer, s);
}

static bool valid_state(WmInstance *c, const char *function, const SerializedState *s) {
    if (s->magic != c->layer->state_magic || s->size != sizeof *s || s->checksum != checksum_of(c->layer, s))
        return wmi_fail(c, "%s: the bytes are not an FMU state of this FMU (wrong header or checksum)", function);
    if (s->fmu_type != (uint32_t)c->type)
        return wmi_fail(c, "%s: the FMU state is of a %s instance, this one is %s", function,
                        type_name((int)s->fmu_type), type_name(c->type));
    const uint32_t m = s->machine_state;
    if (m == 0 || (m & (m - 1)) != 0 || !(m & c->layer->restorable_states[c->type]))
        return wmi_fail(c, "%s: the FMU state holds an unknown machine state %u", function, (unsigned)m);
    if (s->stop_time_defined > 1u || (s->stop_time_defined && !isfinite(s->stop_time)))
        return wmi_fail(c, "%s: the FMU state holds an invalid stop time", function);
    bool sides_valid = (s->modes >> (4 * WM_NQ)) == 0;
    for (int k = 0; k < 2 * WM_NQ; k++) sides_valid &= ((s->modes >> (2 * k)) & 3u) != 3u;
    if (!sides_valid) return wmi_fail(c, "%s: the FMU state holds an invalid end-stop or bound side", function);
    return true;
}

/* An FMU state as the importer holds it: the bytes, and its place in its instance's list of the states not yet
 * freed, so that freeing the instance frees those too. */
struct WmStateNode {
    SerializedState s;
    struct WmStateNode *prev, *next;
    WmInstance *owner;
};
typedef struct WmStateNode StateNode;

static StateNode *new_state(WmInstance *c) {
    StateNode *node = (StateNode *)c->layer->allocate(c, sizeof *node);
    if (!node) return NULL;
    node->owner = c;
    node->prev = NULL;
    node->next = c->states;
    if (c->states) c->states->prev = node;
    c->states = node;
    return node;
}

size_t wmi_state_size(void) { return sizeof(SerializedState); }

bool wmi_get_state(WmInstance *c, const char *function, void **state) {
    StateNode *node = (StateNode *)*state;
    if (!node) {
        node = new_state(c);
        if (!node) return wmi_fail(c, "%s: out of memory", function);
    }
    capture(c, &node->s);
    *state = node;
    return true;
}

bool wmi_set_state(WmInstance *c, const char *function, const void *state) {
    const SerializedState *s = &((const StateNode *)state)->s;
    if (!valid_state(c, function, s)) return false;
    WmModel restored = c->model;
    for (unsigned row = 0; row < WM_N_REALS; row++) *wmi_real_ptr(&restored, row) = s->reals[row];
    const unsigned restored_state = s->machine_state;
    for (unsigned row = 0; row < WM_N_REALS; row++)
        if (!isfinite(s->reals[row]))
            return wmi_fail(c, "%s: %s in the FMU state is not a finite number", function, wm_name_of[row]);
    /* Before initialisation ends the parameters may be half-set; they are checked when it does. */
    char msg[256] = "";
    if (!(restored_state & WM_BEFORE_INITIALIZED) && !wm_check_parameters(&restored, msg, sizeof msg))
        return wmi_fail(c, "%s: the FMU state is invalid: %s", function, msg);
    for (int i = 0; i < WM_NQ; i++) {
        restored.stop_mode[i] = (signed char)((s->modes >> (4 * i)) & 3u) - 1;
        restored.bound_mode[i] = (signed char)((s->modes >> (4 * i + 2)) & 3u) - 1;
    }
    c->model = restored;
    wm_calculate_parameters(&c->model);
    c->state = restored_state;
    c->stop_time_defined = s->stop_time_defined != 0;
    c->stop_time = s->stop_time;
    c->outputs_stale = true;
    c->initial_stale = (c->state & WM_BEFORE_INITIALIZED) != 0;
    return true;
}

void wmi_free_state(WmInstance *c, void **state) {
    (void)c; /* the state may be another instance's: its owner's list and memory callbacks free it */
    if (!state || !*state) return;
    StateNode *node = (StateNode *)*state;
    WmInstance *owner = node->owner;
    if (node->prev) node->prev->next = node->next;
    else owner->states = node->next;
    if (node->next) node->next->prev = node->prev;
    owner->layer->release(owner, node);
    *state = NULL;
}

void wmi_free_all_states(WmInstance *c) {
    while (c->states) {
        void *state = c->states;
        wmi_free_state(c, &state);
    }
}

bool wmi_serialize_state(WmInstance *c, const char *function, const void *state, void *bytes, size_t size) {
    if (size < sizeof(SerializedState))
        return wmi_fail(c, "%s: size %zu is below the %zu bytes needed", function, size, sizeof(SerializedState));
    memcpy(bytes, &((const StateNode *)state)->s, sizeof(SerializedState));
    return true;
}

bool wmi_deserialize_state(WmInstance *c, const char *function, const void *bytes, size_t size, void **state) {
    if (size != sizeof(SerializedState))
        return wmi_fail(c, "%s: %zu bytes given, an FMU state has %zu", function, size, sizeof(SerializedState));
    /* A copy, aligned, so that a rejected call leaves *state as it was. */
    SerializedState copy;
    memcpy(&copy, bytes, sizeof copy);
    if (!valid_state(c, function, &copy)) return false;
    StateNode *node = (StateNode *)*state;
    if (!node) {
        node = new_state(c);
        if (!node) return wmi_fail(c, "%s: out of memory", function);
    }
    node->s = copy;
    *state = node;
    return true;
}
