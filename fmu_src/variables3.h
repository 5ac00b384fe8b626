/* The FMI 3.0 view of the variables table (variables.h): which rows are one FMI 3.0 array variable.  The FMI 3.0
 * layer and the FMI 3.0 model description both take it from wm3_layout, so the two cannot disagree.
 *
 * Two FMI 3.0 FMUs are built from the one layer (fmi3.c): WallMo3 with arrays (q, tau_cmd, ...; the default) and
 * WallMo3s, compiled with -DWM3_ARRAYS=0, without arrays: every row is a scalar with its FMI 2.0 name (q[1],
 * tau_cmd[1], ...) and the event indicators are the scalars z[1] .. z[WM_NZ], for importers that do not support
 * FMI 3.0 arrays.  The value references are the table's rows in both. */
#ifndef WALLMO_VARIABLES3_H
#define WALLMO_VARIABLES3_H

#include <stdbool.h>
#include <stddef.h>

#include "variables.h"

#ifndef WM3_ARRAYS
#define WM3_ARRAYS 1
#endif

typedef struct {
    unsigned first; /* the first row of the table: also the FMI 3.0 value reference */
    unsigned count; /* 1 for a scalar, n for BASE[1] .. BASE[n] */
} Wm3Variable;

typedef struct {
    bool arrays;                            /* WallMo3 (true) or WallMo3s (false) */
    unsigned n;                             /* number of FMI 3.0 variables of the table (event indicators aside) */
    Wm3Variable var[WM_N_VARIABLES];        /* in the table's order */
    unsigned var_of_row[WM_N_VARIABLES];    /* which of var[] holds each row */
    unsigned n_z;                           /* variables of the event indicators from WM3_VR_EVENT_INDICATORS on:
                                               1 (the array z) or WM_NZ (z[1] .. z[WM_NZ]) */
} Wm3Layout;

/* Fill the layout from the table, with arrays (WallMo3) or without (WallMo3s); pure, so every caller (and every
 * thread) may have its own copy. */
void wm3_layout(Wm3Layout *layout, bool arrays);

/* The index in layout->var of the variable with value reference vr, or -1 if vr is no FMI 3.0 variable of the
 * table (an element of an array other than its first, or out of range). */
int wm3_variable_of(const Wm3Layout *layout, unsigned vr);

/* Whether vr is a variable of the event indicators, and which of them it holds: *count from index *first. */
bool wm3_event_indicators_of(const Wm3Layout *layout, unsigned vr, unsigned *first, unsigned *count);

/* The row's name with "[k]" removed when it is part of an array ("q[2]" -> "q"). */
void wm3_base_name(const Wm3Layout *layout, unsigned row, char *out, size_t size);

/* The instantiation token of the FMU with or without arrays: WallMo3's is the FMI 2.0 GUID, WallMo3s's another
 * hash of the table, as its model description is another (importers such as libcosim cache unpacked FMUs by it). */
void wm3_token(bool arrays, char out[WM_GUID_SIZE]);

#endif
