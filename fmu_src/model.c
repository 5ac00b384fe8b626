/* The WallMo arm's equations: docs/dynamics.md writes them out and docs/derive_dynamics.py derives them. */
#include "model.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "variables.h"

void wm_set_defaults(WmModel *m) {
    memset(m, 0, sizeof *m);
#define WM_SET_START(ID, NAME, CAUSALITY, VARIABILITY, INITIAL, START, MIN, MAX, INTERVAL, UNIT, FIELD, ...) \
    m->FIELD = START;
    WM_REALS(WM_SET_START)
    WM_BOOLEANS(WM_SET_START)
#undef WM_SET_START
}

/* The configuration-dependent quantities that M, V, g and their partials share. */
typedef struct {
    double s1, c1, s3, c3, s13, c13;
    double m3t; /* link 3 with the glass */
    double mt;  /* m2 + m3t: what the slide carries */
    double k;   /* m3t lc3 */
    double b;   /* (m2 + m3t) q2 + m2 lc2 */
    double u;   /* q2 c3 - a2 s3 */
    double w;   /* q2 s3 + a2 c3 = -du/dq3 */
} Shared;

static Shared shared(const WmModel *m, const double q[WM_NQ]) {
    const WmParams *p = &m->p;
    Shared s;
    s.s1 = sin(q[0]);
    s.c1 = cos(q[0]);
    s.s3 = sin(q[2]);
    s.c3 = cos(q[2]);
    s.s13 = sin(q[0] + q[2]);
    s.c13 = cos(q[0] + q[2]);
    s.m3t = p->m3 + p->m_payload;
    s.mt = p->m2 + s.m3t;
    s.k = s.m3t * m->c.lc3;
    s.b = s.mt * q[1] + p->m2 * m->c.lc2;
    s.u = q[1] * s.c3 - p->a2 * s.s3;
    s.w = q[1] * s.s3 + p->a2 * s.c3;
    return s;
}

static void mass_matrix(const WmModel *m, const double q[WM_NQ], const Shared *s, double M[WM_NQ][WM_NQ]) {
    const WmParams *p = &m->p;
    const WmCalculated *c = &m->c;
    const double a = c->I1_33 + c->I2_22 + c->I3_33 + p->m1 * c->lc1 * c->lc1 + p->m2 * c->lc2 * c->lc2 +
                     s->m3t * (p->a2 * p->a2 + c->lc3 * c->lc3);
    const double m33 = c->I3_33 + s->m3t * c->lc3 * c->lc3;
    M[0][0] = a + s->mt * q[1] * q[1] + 2.0 * p->m2 * c->lc2 * q[1] + 2.0 * s->k * s->u;
    M[0][1] = M[1][0] = s->m3t * p->a2 - s->k * s->s3;
    M[0][2] = M[2][0] = m33 + s->k * s->u;
    M[1][1] = s->mt;
    M[1][2] = M[2][1] = -s->k * s->s3;
    M[2][2] = m33;
}

/* Centrifugal and Coriolis V(q, qd). */
static void coriolis(const double qd[WM_NQ], const Shared *s, double v[WM_NQ]) {
    v[0] = 2.0 * qd[0] * qd[1] * (s->b + s->k * s->c3) - s->k * s->w * (2.0 * qd[0] * qd[2] + qd[2] * qd[2]);
    v[1] = -qd[0] * qd[0] * s->b - s->k * s->c3 * (qd[0] + qd[2]) * (qd[0] + qd[2]);
    v[2] = s->k * qd[0] * (s->w * qd[0] + 2.0 * qd[1] * s->c3);
}

static void gravity(const WmModel *m, const Shared *s, double gq[WM_NQ]) {
    const WmParams *p = &m->p;
    gq[0] = p->g * ((s->b + p->m1 * m->c.lc1) * s->c1 + s->m3t * p->a2 * s->s1 + s->k * s->c13);
    gq[1] = p->g * s->mt * s->s1;
    gq[2] = p->g * s->k * s->c13;
}

/* The side of joint i's range the joint is on, from q (past the limit, not at it): the equations take it from the
 * state in both interfaces, so that the derivatives at any point an importer sets are the arm's. */
static int stop_side(const WmModel *m, int i, double q) {
    return q > m->p.q_max[i] ? WM_ABOVE : (q < m->p.q_min[i] ? WM_BELOW : WM_INSIDE);
}

/* The end stop's effort on joint i on that side: a spring-damper past the limit. */
static double stop_effort(const WmParams *p, int i, int side, double q, double qd) {
    if (side == WM_INSIDE) return 0.0;
    const double pen = q - (side == WM_ABOVE ? p->q_max[i] : p->q_min[i]);
    return -p->k_stop[i] * pen - p->d_stop[i] * qd;
}

static double clamp(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

/* Solve M y = r for the symmetric positive definite 3x3 M by Cholesky: the arm's M is positive definite for
 * every physical parameter set (wm_check_parameters), so no pivoting is needed. */
static void solve_spd(double M[WM_NQ][WM_NQ], const double r[WM_NQ], double y[WM_NQ]) {
    const double l11 = sqrt(M[0][0]);
    const double l21 = M[1][0] / l11;
    const double l31 = M[2][0] / l11;
    const double l22 = sqrt(M[1][1] - l21 * l21);
    const double l32 = (M[2][1] - l31 * l21) / l22;
    const double l33 = sqrt(M[2][2] - l31 * l31 - l32 * l32);
    const double z1 = r[0] / l11;
    const double z2 = (r[1] - l21 * z1) / l22;
    const double z3 = (r[2] - l31 * z1 - l32 * z2) / l33;
    y[2] = z3 / l33;
    y[1] = (z2 - l32 * y[2]) / l22;
    y[0] = (z1 - l21 * y[1] - l31 * y[2]) / l11;
}

/* qdd = M^-1 (tau + tau_stop - V - g - F) [eq. 5], with the applied tau the clamped command. */
static void acceleration(const WmModel *m, const double x[WM_NX], const Shared *s, double qdd[WM_NQ]) {
    const WmParams *p = &m->p;
    const double *q = x, *qd = x + WM_NQ;
    double M[WM_NQ][WM_NQ], v[WM_NQ], gq[WM_NQ], r[WM_NQ];
    mass_matrix(m, q, s, M);
    coriolis(qd, s, v);
    gravity(m, s, gq);
    for (int i = 0; i < WM_NQ; i++) {
        const double tau = clamp(m->tau_cmd[i], p->tau_min[i], p->tau_max[i]);
        r[i] = tau + stop_effort(p, i, stop_side(m, i, q[i]), q[i], qd[i]) - v[i] - gq[i] - p->kf[i] * qd[i];
    }
    solve_spd(M, r, qdd);
}

void wm_derivatives(const WmModel *m, const double x[WM_NX], double dx[WM_NX]) {
    const Shared s = shared(m, x);
    for (int i = 0; i < WM_NQ; i++) dx[i] = x[WM_NQ + i];
    acceleration(m, x, &s, dx + WM_NQ);
}

static void tool_pose(const WmParams *p, const double q[WM_NQ], const Shared *s, double pose[3]) {
    pose[0] = p->a2 * s->s1 + p->delta_y * s->c13 + p->delta_x * s->s13 + q[1] * s->c1;
    pose[1] = -p->a2 * s->c1 - p->delta_x * s->c13 + p->delta_y * s->s13 + q[1] * s->s1;
    pose[2] = q[0] + q[2] - 0.5 * WM_PI;
}

void wm_update_outputs(WmModel *m) {
    const WmParams *p = &m->p;
    const double *q = m->x;
    const Shared s = shared(m, q);
    WmOutputs *o = &m->out;
    acceleration(m, m->x, &s, o->qdd);
    gravity(m, &s, o->tau_hold);
    tool_pose(p, q, &s, o->pose);
    for (int i = 0; i < WM_NQ; i++) {
        o->tau[i] = clamp(m->tau_cmd[i], p->tau_min[i], p->tau_max[i]);
        o->saturated[i] = m->hold_modes ? m->bound_mode[i] != WM_INSIDE
                                        : m->tau_cmd[i] <= p->tau_min[i] || m->tau_cmd[i] >= p->tau_max[i];
        o->at_limit[i] = (m->hold_modes ? m->stop_mode[i] : stop_side(m, i, q[i])) != WM_INSIDE;
    }
}

void wm_calculate_parameters(WmModel *m) {
    const WmParams *p = &m->p;
    m->c.lc1 = p->h1 / 2.0 + p->lc1_offset;
    m->c.lc2 = p->h2 / 2.0 + p->lc2_offset;
    m->c.lc3 = 2.0 * p->h3 / 3.0 + p->lc3_offset;
    m->c.I1_33 = p->m1 * p->r1 * p->r1 / 12.0;
    m->c.I2_22 = p->m2 * (3.0 * p->r2 * p->r2 + p->h2 * p->h2) / 12.0;
    m->c.I3_33 = (p->m3 + p->m_payload) * (p->w3 * p->w3 + p->h3 * p->h3) / 12.0;
}

void wm_initialize(WmModel *m) {
    wm_calculate_parameters(m);
    for (int i = 0; i < WM_NQ; i++) {
        m->x[i] = m->p.q_start[i];
        m->x[WM_NQ + i] = m->p.qd_start[i];
        m->stop_mode[i] = m->bound_mode[i] = WM_INSIDE;
    }
    wm_update_modes(m);
    wm_update_outputs(m);
}

/* The shortest %g that reads back as v: a value one ulp outside a bound must not print as the bound. */
static void format_number(char *out, size_t size, double v) {
    for (int digits = 6; digits < 17; digits++) {
        snprintf(out, size, "%.*g", digits, v);
        if (strtod(out, NULL) == v) return;
    }
    snprintf(out, size, "%.17g", v);
}

static bool in_range(double v, double min, double max, enum WmInterval interval) {
    const bool above_min = interval == WM_INTERVAL_open_min ? v > min : v >= min;
    const bool below_max = interval == WM_INTERVAL_open_max ? v < max : v <= max;
    return above_min && below_max;
}

static void out_of_range(char *msg, size_t size, const char *name, double v, const char *min, const char *max,
                         enum WmInterval interval, const char *unit) {
    char value[32];
    format_number(value, sizeof value, v);
    snprintf(msg, size, "%s = %s is outside its range %c%s, %s%c%s%s", name, value,
             interval == WM_INTERVAL_open_min ? '(' : '[', min, max, interval == WM_INTERVAL_open_max ? ')' : ']',
             unit[0] ? " " : "", unit);
}

bool wm_check_parameters(const WmModel *m, char *msg, size_t size) {
    const WmParams *p = &m->p;
#define WM_CHECK_FINITE(ID, NAME, CAUSALITY, VARIABILITY, INITIAL, START, MIN, MAX, INTERVAL, UNIT, FIELD, ...) \
    if (!isfinite(m->FIELD)) {                                                                                 \
        snprintf(msg, size, "%s = %g is not a finite number", NAME, m->FIELD);                                 \
        return false;                                                                                          \
    }
    WM_REALS(WM_CHECK_FINITE)
#undef WM_CHECK_FINITE
    /* Row by row in the table's order, so that of several bad values the message names the first; rows other than
     * parameters have no bounds and pass. */
#define WM_CHECK_RANGE(ID, NAME, CAUSALITY, VARIABILITY, INITIAL, START, MIN, MAX, INTERVAL, UNIT, FIELD, ...) \
    if (!in_range(m->FIELD, MIN, MAX, WM_INTERVAL_##INTERVAL)) {                                              \
        out_of_range(msg, size, NAME, m->FIELD, #MIN, #MAX, WM_INTERVAL_##INTERVAL, UNIT);                   \
        return false;                                                                                         \
    }
    WM_REALS(WM_CHECK_RANGE)
#undef WM_CHECK_RANGE
    /* What no single range can say. */
    for (int i = 0; i < WM_NQ; i++) {
        if (!(p->q_min[i] < p->q_max[i])) {
            snprintf(msg, size, "q_min[%d] = %g must be below q_max[%d] = %g", i + 1, p->q_min[i], i + 1, p->q_max[i]);
            return false;
        }
        /* The arm starts inside its range: a start in an end stop would fling it out at once. */
        if (!(p->q_start[i] >= p->q_min[i] && p->q_start[i] <= p->q_max[i])) {
            snprintf(msg, size, "q_start[%d] = %g is outside [q_min[%d], q_max[%d]] = [%g, %g]", i + 1, p->q_start[i],
                     i + 1, i + 1, p->q_min[i], p->q_max[i]);
            return false;
        }
        /* Today's ranges (tau_min below 0, tau_max above) imply it; kept for when a range changes. */
        if (!(p->tau_min[i] < p->tau_max[i])) {
            snprintf(msg, size, "tau_min[%d] = %g must be below tau_max[%d] = %g", i + 1, p->tau_min[i], i + 1,
                     p->tau_max[i]);
            return false;
        }
    }
    /* Joint 3 alone must have inertia, or M is singular. */
    WmModel trial = *m;
    wm_calculate_parameters(&trial);
    if (!(trial.c.I3_33 + (p->m3 + p->m_payload) * trial.c.lc3 * trial.c.lc3 > 0.0)) {
        snprintf(msg, size, "link 3 has no inertia about joint 3 (w3, h3 and lc3 = 2 h3/3 + lc3_offset all zero)");
        return false;
    }
    return true;
}

double wm_substeps(const WmParams *p, double h) {
    /* The factor keeps a step that is a whole multiple of h_int from taking one more substep by rounding. */
    const double n = ceil(h / p->h_int * (1.0 - 1e-12));
    return n < 1.0 ? 1.0 : n;
}

long wm_advance(WmModel *m, double h) {
    const long n = (long)wm_substeps(&m->p, h);
    const double hs = h / (double)n;
    double k1[WM_NX], k2[WM_NX], k3[WM_NX], k4[WM_NX], xt[WM_NX];
    for (long step = 0; step < n; step++) {
        wm_derivatives(m, m->x, k1);
        for (int j = 0; j < WM_NX; j++) xt[j] = m->x[j] + 0.5 * hs * k1[j];
        wm_derivatives(m, xt, k2);
        for (int j = 0; j < WM_NX; j++) xt[j] = m->x[j] + 0.5 * hs * k2[j];
        wm_derivatives(m, xt, k3);
        for (int j = 0; j < WM_NX; j++) xt[j] = m->x[j] + hs * k3[j];
        wm_derivatives(m, xt, k4);
        for (int j = 0; j < WM_NX; j++) m->x[j] += hs / 6.0 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]);
    }
    return n;
}

void wm_tangent(const WmModel *m, const double dx[WM_NX], const double du[WM_NQ], WmOutputs *d) {
    const WmParams *p = &m->p;
    const double *q = m->x, *qd = m->x + WM_NQ;
    const double *dq = dx, *dqd = dx + WM_NQ;
    const Shared s = shared(m, q);
    double M[WM_NQ][WM_NQ], qdd[WM_NQ];
    mass_matrix(m, q, &s, M);
    acceleration(m, m->x, &s, qdd);
    memset(d, 0, sizeof *d);

    /* dM = dM/dq2 dq2 + dM/dq3 dq3 (M does not depend on q1). */
    const double dm11 = 2.0 * (s.b + s.k * s.c3) * dq[1] - 2.0 * s.k * s.w * dq[2];
    const double dm12 = -s.k * s.c3 * dq[2];
    const double dm13 = s.k * s.c3 * dq[1] - s.k * s.w * dq[2];
    const double dm23 = -s.k * s.c3 * dq[2];
    const double dM_qdd[WM_NQ] = {dm11 * qdd[0] + dm12 * qdd[1] + dm13 * qdd[2], dm12 * qdd[0] + dm23 * qdd[2],
                                  dm13 * qdd[0] + dm23 * qdd[1]};

    /* dV: partials wrt q2, q3 and qd. */
    const double a3 = 2.0 * qd[0] * qd[2] + qd[2] * qd[2];
    const double sum13 = qd[0] + qd[2];
    double dv[WM_NQ];
    dv[0] = (2.0 * qd[0] * qd[1] * s.mt - s.k * s.s3 * a3) * dq[1] +
            (-2.0 * qd[0] * qd[1] * s.k * s.s3 - s.k * s.u * a3) * dq[2] +
            (2.0 * qd[1] * (s.b + s.k * s.c3) - 2.0 * s.k * s.w * qd[2]) * dqd[0] +
            2.0 * qd[0] * (s.b + s.k * s.c3) * dqd[1] - 2.0 * s.k * s.w * sum13 * dqd[2];
    dv[1] = -qd[0] * qd[0] * s.mt * dq[1] + s.k * s.s3 * sum13 * sum13 * dq[2] +
            (-2.0 * qd[0] * s.b - 2.0 * s.k * s.c3 * sum13) * dqd[0] - 2.0 * s.k * s.c3 * sum13 * dqd[2];
    dv[2] = s.k * qd[0] * qd[0] * s.s3 * dq[1] + s.k * qd[0] * (s.u * qd[0] - 2.0 * qd[1] * s.s3) * dq[2] +
            2.0 * s.k * (s.w * qd[0] + qd[1] * s.c3) * dqd[0] + 2.0 * s.k * qd[0] * s.c3 * dqd[1];

    /* dg, also the tangent of the holding torque. */
    d->tau_hold[0] = p->g * ((-(s.b + p->m1 * m->c.lc1) * s.s1 + s.m3t * p->a2 * s.c1 - s.k * s.s13) * dq[0] +
                             s.mt * s.c1 * dq[1] - s.k * s.s13 * dq[2]);
    d->tau_hold[1] = p->g * s.mt * s.c1 * dq[0];
    d->tau_hold[2] = -p->g * s.k * s.s13 * (dq[0] + dq[2]);

    double dr[WM_NQ];
    for (int i = 0; i < WM_NQ; i++) {
        /* The clamp passes a change of the command inside the bounds and none outside. */
        const bool inside = m->tau_cmd[i] > p->tau_min[i] && m->tau_cmd[i] < p->tau_max[i];
        d->tau[i] = inside ? du[i] : 0.0;
        const bool in_stop = stop_side(m, i, q[i]) != WM_INSIDE;
        const double dstop = in_stop ? -p->k_stop[i] * dq[i] - p->d_stop[i] * dqd[i] : 0.0;
        dr[i] = d->tau[i] + dstop - dv[i] - d->tau_hold[i] - p->kf[i] * dqd[i] - dM_qdd[i];
    }
    /* From M qdd = r: M dqdd = dr - dM qdd. */
    solve_spd(M, dr, d->qdd);

    /* Tool pose: the Jacobian of eq. (3) times dq. */
    const double dxq1 = p->a2 * s.c1 - p->delta_y * s.s13 + p->delta_x * s.c13 - q[1] * s.s1;
    const double dxq3 = -p->delta_y * s.s13 + p->delta_x * s.c13;
    const double dyq1 = p->a2 * s.s1 + p->delta_x * s.s13 + p->delta_y * s.c13 + q[1] * s.c1;
    const double dyq3 = p->delta_x * s.s13 + p->delta_y * s.c13;
    d->pose[0] = dxq1 * dq[0] + s.c1 * dq[1] + dxq3 * dq[2];
    d->pose[1] = dyq1 * dq[0] + s.s1 * dq[1] + dyq3 * dq[2];
    d->pose[2] = dq[0] + dq[2];
}

/* The indicators of value v against [lo, hi] with the side it is held on: each positive while v is on the inside of
 * its bound and 0 where v crosses it; past a bound, that bound's indicator is moved by eps, so that it is -eps, not
 * 0, just after the event that switched the side, and v must come eps back inside to leave. */
static void bound_indicators(double v, double lo, double hi, double eps, int side, double *z_lo, double *z_hi) {
    *z_lo = v - lo - (side == WM_BELOW ? eps : 0.0);
    *z_hi = hi - v - (side == WM_ABOVE ? eps : 0.0);
}

void wm_event_indicators(const WmModel *m, double z[WM_NZ]) {
    const WmParams *p = &m->p;
    for (int i = 0; i < WM_NQ; i++) {
        bound_indicators(m->x[i], p->q_min[i], p->q_max[i], WM_HYSTERESIS, m->stop_mode[i], &z[4 * i + 0],
                         &z[4 * i + 1]);
        bound_indicators(m->tau_cmd[i], p->tau_min[i], p->tau_max[i],
                         WM_HYSTERESIS * fmax(-p->tau_min[i], p->tau_max[i]), m->bound_mode[i], &z[4 * i + 2],
                         &z[4 * i + 3]);
    }
}

/* The side that indicators z_lo, z_hi call for: past the bound whose indicator is at or below 0. */
static signed char side_of(double z_lo, double z_hi) {
    return z_hi <= 0.0 ? WM_ABOVE : (z_lo <= 0.0 ? WM_BELOW : WM_INSIDE);
}

bool wm_update_modes(WmModel *m) {
    double z[WM_NZ];
    wm_event_indicators(m, z);
    bool changed = false;
    for (int i = 0; i < WM_NQ; i++) {
        const signed char stop = side_of(z[4 * i + 0], z[4 * i + 1]);
        const signed char bound = side_of(z[4 * i + 2], z[4 * i + 3]);
        changed |= stop != m->stop_mode[i] || bound != m->bound_mode[i];
        m->stop_mode[i] = stop;
        m->bound_mode[i] = bound;
    }
    return changed;
}
