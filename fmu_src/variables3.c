/* Rows of the table that form FMI 3.0 arrays, or none (variables3.h). */
#include "variables3.h"

#include "model.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define WM_ROW_KEY(ID, NAME, CAUSALITY, VARIABILITY, INITIAL, ...) {NAME, #CAUSALITY " " #VARIABILITY " " #INITIAL},
static const struct {
    const char *name, *kind;
} rows[WM_N_VARIABLES] = {WM_REALS(WM_ROW_KEY) WM_BOOLEANS(WM_ROW_KEY)};
#undef WM_ROW_KEY

/* "base[k]": the length of base and k; 0 when the name is no array element. */
static size_t split(const char *name, long *k) {
    const char *open = strrchr(name, '[');
    const size_t len = strlen(name);
    if (!open || open == name || len < 3 || name[len - 1] != ']') return 0;
    char *end = NULL;
    *k = strtol(open + 1, &end, 10);
    if (end != name + len - 1 || *k < 1) return 0;
    return (size_t)(open - name);
}

void wm3_layout(Wm3Layout *l, bool arrays) {
    memset(l, 0, sizeof *l);
    l->arrays = arrays;
    l->n_z = arrays ? 1 : WM_NZ;
    for (unsigned row = 0; row < WM_N_VARIABLES; row++) {
        long k = 0, k_prev = 0;
        const size_t base = split(rows[row].name, &k);
        if (arrays && row > 0 && base > 0 && k > 1) {
            const unsigned prev = row - 1;
            const size_t base_prev = split(rows[prev].name, &k_prev);
            const bool same_type = (row < WM_N_REALS) == (prev < WM_N_REALS);
            if (same_type && base_prev == base && k_prev == k - 1 && strncmp(rows[row].name, rows[prev].name, base) == 0 &&
                strcmp(rows[row].kind, rows[prev].kind) == 0) {
                const unsigned v = l->var_of_row[prev];
                if (l->var[v].first + l->var[v].count == row) {
                    l->var[v].count++;
                    l->var_of_row[row] = v;
                    continue;
                }
            }
        }
        /* A new variable: with arrays "base[1]" starts one, anything else is a scalar. */
        l->var[l->n].first = row;
        l->var[l->n].count = 1;
        l->var_of_row[row] = l->n;
        l->n++;
    }
}

int wm3_variable_of(const Wm3Layout *l, unsigned vr) {
    if (vr >= WM_N_VARIABLES) return -1;
    const unsigned v = l->var_of_row[vr];
    return l->var[v].first == vr ? (int)v : -1;
}

bool wm3_event_indicators_of(const Wm3Layout *l, unsigned vr, unsigned *first, unsigned *count) {
    if (vr < WM3_VR_EVENT_INDICATORS || vr - WM3_VR_EVENT_INDICATORS >= l->n_z) return false;
    *count = WM_NZ / l->n_z;
    *first = (vr - WM3_VR_EVENT_INDICATORS) * *count;
    return true;
}

void wm3_base_name(const Wm3Layout *l, unsigned row, char *out, size_t size) {
    long k = 0;
    const size_t base = split(rows[row].name, &k);
    if (l->var[l->var_of_row[row]].count > 1 && base > 0)
        snprintf(out, size, "%.*s", (int)base, rows[row].name);
    else
        snprintf(out, size, "%s", rows[row].name);
}

void wm3_token(bool arrays, char out[WM_GUID_SIZE]) {
    if (arrays)
        wm_guid(out);
    else
        wm_guid_variant("FMI 3.0 without arrays", out);
}
