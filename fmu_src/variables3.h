/* The FMI 3.0 view of the variables table (variables.h): which rows are one FMI 3.0 array variable.  The FMI 3.0
 * layer and the FMI 3.0 model description both take it from wm3_layout, so the two cannot disagree. */
#ifndef WALLMO_VARIABLES3_H
#define WALLMO_VARIABLES3_H

#include <stdbool.h>
#include <stddef.h>

#include "variables.h"

typedef struct {
    unsigned first; /* the first row of the table: also the FMI 3.0 value reference */
    unsigned count; /* 1 for a scalar, n for BASE[1] .. BASE[n] */
} Wm3Variable;

typedef struct {
    unsigned n;                             /* number of FMI 3.0 variables of the table (event indicators aside) */
    Wm3Variable var[WM_N_VARIABLES];        /* in the table's order */
    unsigned var_of_row[WM_N_VARIABLES];    /* which of var[] holds each row */
} Wm3Layout;

/* Fill the layout from the table; pure, so every caller (and every thread) may have its own copy. */
void wm3_layout(Wm3Layout *layout);

/* The index in layout->var of the variable with value reference vr, or -1 if vr is no FMI 3.0 variable of the
 * table (an element of an array other than its first, or out of range). */
int wm3_variable_of(const Wm3Layout *layout, unsigned vr);

/* The row's name with "[k]" removed when it is part of an array ("q[2]" -> "q"). */
void wm3_base_name(const Wm3Layout *layout, unsigned row, char *out, size_t size);

#endif
