/* Every parameter's range (variables.h) as both FMI layers enforce it at fmi2EnterInitializationMode /
 * fmi3EnterInitializationMode: one ulp outside either end (the end itself where it is open) is refused with a
 * message naming the parameter, its value, the range and the unit; the end itself (one ulp inside where it is
 * open) is accepted.  The bounds are read from the table, so that a range changed there is tested as it is. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "variables3.h"

typedef struct {
    const char *name, *causality, *min_text, *max_text, *unit;
    double start, min, max;
    enum WmInterval interval;
} Range;

#define WM_RANGE_ROW(ID, NAME, CAUSALITY, VARIABILITY, INITIAL, START, MIN, MAX, INTERVAL, UNIT, ...) \
    {NAME, #CAUSALITY, #MIN, #MAX, UNIT, START, MIN, MAX, WM_INTERVAL_##INTERVAL},
static const Range ranges[WM_N_REALS] = {WM_REALS(WM_RANGE_ROW)};
#undef WM_RANGE_ROW

static Wm3Layout layout;

/* The parameter values of one case, by row; `changed` lists the rows that differ from the start values. */
typedef struct {
    double value[WM_N_REALS];
    unsigned changed[3];
    unsigned n_changed;
} Case;

static void change(Case *k, unsigned row, double v) {
    k->value[row] = v;
    for (unsigned i = 0; i < k->n_changed; i++)
        if (k->changed[i] == row) return;
    k->changed[k->n_changed++] = row;
}

/* q_min < q_max and q_min <= q_start <= q_max are checks across the rows of a joint, so a limit tested at the far
 * end of its range needs its partner at the far end of the partner's range and the start moved inside.  Where the
 * two ranges end together (q_min at the top of [-pi, pi], q_max at the bottom) no partner is beyond the end, and
 * the tested limit stays one ulp inside it.  A start at the end of its range takes the limit on that side along
 * (q_start's ranges are those of the limits). */
static void keep_limits_ordered(Case *k, unsigned row) {
    if (row >= VR_Q_MIN1 && row <= VR_Q_MIN3) {
        const unsigned partner = VR_Q_MAX1 + (row - VR_Q_MIN1), start = VR_Q_START1 + (row - VR_Q_MIN1);
        if (k->value[row] >= k->value[partner]) change(k, partner, ranges[partner].max);
        if (k->value[row] >= k->value[partner]) change(k, row, nextafter(k->value[partner], -INFINITY));
        if (k->value[start] < k->value[row]) change(k, start, k->value[row]);
        if (k->value[start] > k->value[partner]) change(k, start, k->value[partner]);
    } else if (row >= VR_Q_MAX1 && row <= VR_Q_MAX3) {
        const unsigned partner = VR_Q_MIN1 + (row - VR_Q_MAX1), start = VR_Q_START1 + (row - VR_Q_MAX1);
        if (k->value[row] <= k->value[partner]) change(k, partner, ranges[partner].min);
        if (k->value[row] <= k->value[partner]) change(k, row, nextafter(k->value[partner], INFINITY));
        if (k->value[start] > k->value[row]) change(k, start, k->value[row]);
        if (k->value[start] < k->value[partner]) change(k, start, k->value[partner]);
    } else if (row >= VR_Q_START1 && row <= VR_Q_START3) {
        const unsigned lo = VR_Q_MIN1 + (row - VR_Q_START1), hi = VR_Q_MAX1 + (row - VR_Q_START1);
        if (k->value[row] < k->value[lo]) change(k, lo, k->value[row]);
        if (k->value[row] > k->value[hi]) change(k, hi, k->value[row]);
    }
}

static Case make_case(unsigned row, double v, bool accepted) {
    Case k;
    memset(&k, 0, sizeof k);
    for (unsigned r = 0; r < WM_N_REALS; r++) k.value[r] = ranges[r].start;
    change(&k, row, v);
    if (accepted) keep_limits_ordered(&k, row);
    return k;
}

/* The message names the row, the value as set (it reads back exactly) and the range as the table writes it. */
static void check_message(unsigned row, double v) {
    const Range *r = &ranges[row];
    char head[128], tail[160];
    snprintf(head, sizeof head, "invalid parameter: %s = ", r->name);
    snprintf(tail, sizeof tail, " is outside its range %c%s, %s%c%s%s", r->interval == WM_INTERVAL_open_min ? '(' : '[',
             r->min_text, r->max_text, r->interval == WM_INTERVAL_open_max ? ')' : ']', r->unit[0] ? " " : "",
             r->unit);
    const char *at = strstr(last_message, head);
    CHECK(at != NULL);
    if (!at) return;
    char *end = NULL;
    const double shown = strtod(at + strlen(head), &end);
    CHECK(shown == v);
    CHECK(strcmp(end, tail) == 0);
}

static void run2(unsigned row, const Case *k, bool accepted) {
    fmi2Component c = fmi2Instantiate("ranges2", fmi2CoSimulation, wallmo_token(), "", &fmi2_callbacks, false, false);
    CHECK(c);
    if (!c) return;
    CHECK_STATUS(fmi2SetupExperiment(c, false, 0, 0, false, 0), fmi2OK);
    for (unsigned i = 0; i < k->n_changed; i++) {
        const fmi2ValueReference vr = k->changed[i];
        CHECK_STATUS(fmi2SetReal(c, &vr, 1, &k->value[vr]), fmi2OK);
    }
    if (accepted) {
        CHECK_STATUS(fmi2EnterInitializationMode(c), fmi2OK);
        CHECK_STATUS(fmi2ExitInitializationMode(c), fmi2OK);
    } else {
        CHECK_STATUS(fmi2EnterInitializationMode(c), fmi2Error);
        check_message(row, k->value[row]);
    }
    fmi2FreeInstance(c);
}

/* FMI 3.0 sets the variable of each changed row whole: an array (WallMo3) with the start values of its other
 * elements, a scalar (WallMo3s) alone. */
static void run3(unsigned row, const Case *k, bool accepted) {
    fmi3Instance c = fmi3InstantiateCoSimulation("ranges3", wallmo_token3(), NULL, false, false, false, false, NULL, 0,
                                                 NULL, fmi3_logger, NULL);
    CHECK(c);
    if (!c) return;
    for (unsigned i = 0; i < k->n_changed; i++) {
        const Wm3Variable *v = &layout.var[layout.var_of_row[k->changed[i]]];
        const fmi3ValueReference vr = v->first;
        CHECK_STATUS(fmi3SetFloat64(c, &vr, 1, &k->value[v->first], v->count), fmi3OK);
    }
    if (accepted) {
        CHECK_STATUS(fmi3EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0), fmi3OK);
        CHECK_STATUS(fmi3ExitInitializationMode(c), fmi3OK);
    } else {
        CHECK_STATUS(fmi3EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0), fmi3Error);
        check_message(row, k->value[row]);
    }
    fmi3FreeInstance(c);
}

static void run(unsigned row, double v, bool accepted) {
    const Case k = make_case(row, v, accepted);
    run2(row, &k, accepted);
    run3(row, &k, accepted);
}

int main(void) {
    wm3_layout(&layout, WM3_ARRAYS);
    unsigned n_parameters = 0;
    for (unsigned row = 0; row < WM_N_REALS; row++) {
        const Range *r = &ranges[row];
        /* Every parameter has a range holding its start value; nothing else has one. */
        if (strcmp(r->causality, "parameter") != 0) {
            CHECK(r->min == -INFINITY && r->max == INFINITY);
            continue;
        }
        n_parameters++;
        CHECK(isfinite(r->min) && isfinite(r->max) && r->min < r->max);
        CHECK(r->interval == WM_INTERVAL_open_min ? r->start > r->min : r->start >= r->min);
        CHECK(r->interval == WM_INTERVAL_open_max ? r->start < r->max : r->start <= r->max);

        const bool open_min = r->interval == WM_INTERVAL_open_min, open_max = r->interval == WM_INTERVAL_open_max;
        run(row, open_min ? r->min : nextafter(r->min, -INFINITY), false);
        run(row, open_min ? nextafter(r->min, INFINITY) : r->min, true);
        run(row, open_max ? r->max : nextafter(r->max, INFINITY), false);
        run(row, open_max ? nextafter(r->max, -INFINITY) : r->max, true);
    }
    CHECK(n_parameters > 0);
    return test_report("test_ranges");
}
