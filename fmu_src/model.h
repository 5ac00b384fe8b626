/* The WallMo arm's equations (docs/dynamics.md), with no FMI in them.
 *
 * State x = (q1, q2, q3, qd1, qd2, qd3); input tau_cmd; the fields of WmModel are the storage that the variables
 * table (variables.h) points into. */
#ifndef WALLMO_MODEL_H
#define WALLMO_MODEL_H

#include <stdbool.h>
#include <stddef.h>

#define WM_NQ 3
#define WM_NX 6
/* Per joint: q - q_min, q_max - q, tau_cmd - tau_min, tau_max - tau_cmd (end stops and actuator bounds), each
 * moved by WM_HYSTERESIS while the joint is past that bound (wm_event_indicators). */
#define WM_NZ 12
/* How far, relative to the bound's scale (1 for q in rad or m, |bound| for tau), a value must come back inside a
 * bound it went past before Model Exchange lets the joint leave that bound: so no event indicator is zero just
 * after the event that switched it, and an event-locating solver never finds the same root again at once. */
#define WM_HYSTERESIS 1e-9

#define WM_PI 3.14159265358979323846

typedef struct {
    double a2, delta_x, delta_y;
    double m1, m2, m3, m_payload;
    double r1, r2, h1, h2, w3, d3, h3;
    double lc1_offset, lc2_offset, lc3_offset;
    double kf[WM_NQ];
    double g;
    double q_min[WM_NQ], q_max[WM_NQ];
    double tau_min[WM_NQ], tau_max[WM_NQ];
    double k_stop[WM_NQ], d_stop[WM_NQ];
    double h_int;
    double q_start[WM_NQ], qd_start[WM_NQ];
} WmParams;

/* Parameters calculated from WmParams (FMI calculatedParameter): the centres of mass follow the dimensions, so
 * that a changed h1, h2 or h3 moves them too, and the inertias. */
typedef struct {
    double lc1, lc2, lc3;
    double I1_33, I2_22, I3_33;
} WmCalculated;

/* Everything that follows from the state, the input and the parameters. */
typedef struct {
    double qdd[WM_NQ];
    double tau[WM_NQ];
    double tau_hold[WM_NQ];
    double pose[3];
    bool saturated[WM_NQ];
    bool at_limit[WM_NQ];
} WmOutputs;

/* Which side of a range a value is on: inside, past the upper or past the lower bound. */
enum { WM_INSIDE = 0, WM_ABOVE = 1, WM_BELOW = -1 };

typedef struct {
    WmParams p;
    WmCalculated c;
    double time;
    double tau_cmd[WM_NQ];
    double x[WM_NX];
    WmOutputs out;
    /* Model Exchange holds, between events, which side of its range each joint (stop) and each command (bound)
     * is on, and switches them only in wm_update_modes: the discrete outputs at_limit and saturated are these
     * sides, and the event indicators move away from 0 by WM_HYSTERESIS past a bound.  The equations take the
     * sides from the state in both interfaces; Co-Simulation (hold_modes false) takes the flags from it too. */
    bool hold_modes;
    signed char stop_mode[WM_NQ], bound_mode[WM_NQ];
} WmModel;

/* Start values of the variables table; states zero until wm_initialize. */
void wm_set_defaults(WmModel *m);

/* True when the parameters make a physical arm; else false with a message in msg saying which one is wrong. */
bool wm_check_parameters(const WmModel *m, char *msg, size_t size);

/* Calculated parameters, then the states from q_start and qd_start. */
void wm_calculate_parameters(WmModel *m);
void wm_initialize(WmModel *m);

/* dx/dt at state x with the model's held input tau_cmd. */
void wm_derivatives(const WmModel *m, const double x[WM_NX], double dx[WM_NX]);

/* Fill m->out from m->x and m->tau_cmd. */
void wm_update_outputs(WmModel *m);

/* Integrate over h > 0 with the input held, in equal classical Runge-Kutta substeps of at most p.h_int.
 * Returns the number of substeps. */
long wm_advance(WmModel *m, double h);

/* Number of substeps wm_advance would take for h. */
double wm_substeps(const WmParams *p, double h);

/* Exact forward derivative: given seeds dx of the state and du of tau_cmd, the tangents of every output
 * (qdd, tau, tau_hold, pose) at the model's current point.  Boolean outputs are left false. */
void wm_tangent(const WmModel *m, const double dx[WM_NX], const double du[WM_NQ], WmOutputs *d_out);

void wm_event_indicators(const WmModel *m, double z[WM_NZ]);

/* Model Exchange, at an event: switch the side of every stop and bound whose event indicator is at or below 0
 * (and, with no side held yet, set them from the values).  Returns whether one changed. */
bool wm_update_modes(WmModel *m);

#endif
