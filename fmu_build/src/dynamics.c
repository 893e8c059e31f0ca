/*
 * Eqs. (6)-(7): the object's motion under thrust, viscous force and the
 * external disturbance, integrated between two communication instants with the
 * Dormand-Prince 5(4) pair, under one of two numerics (the parameter numerics,
 * fmu_build/MODEL.md "Integration between communication points"):
 *
 * - switch-located (0, the default): the FMU's own trajectory.  Each trial step is
 *   taken with the thrust's switches frozen as they are at its start (ThrustPattern,
 *   thrust.c): a nozzle within reach or not, its centre covered or not, each vertex
 *   beyond an edge of its opening or not, each wet face on the main jet's side or the
 *   counter-jet's, within the reach, pushed.  The right-hand side is then smooth
 *   within the step, so the embedded error estimate is sound, and the error norm is
 *   absolute (position_tolerance, in m of position; a velocity error counts times
 *   ERROR_HORIZON), so a part far from the origin is integrated as accurately as one
 *   near it.  At the step's end the switches are compared; a flip whose jump matters
 *   at the tolerance is located on the step's dense output and the step ends just
 *   after it, where the integration goes on with the new switches; the others are
 *   stepped over, their jump taken into the next right-hand side.  An importer's
 *   tolerance can only tighten position_tolerance.
 * - paper-ode45 (1): MATLAB ode45's method and defaults (rtol 1e-3, atol 1e-6 and
 *   its error norm), the switches stepped over: the numerics the paper names ("between
 *   step the integration method is ODE45") and AirJet's default before issue 39.
 *
 * The failure pattern is piecewise constant on a time grid of period
 * failure_period, so the integration restarts at each cell edge.
 */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model.h"

/* The acceleration (eq. 7) under thrust w at state s. */
static void motion(const ModelData *md, const double s[AIRJET_N_STATES], Wrench w, double ds[AIRJET_N_STATES]) {
    const double c = md->K * md->eta; /* eq. (6) */
    ds[0] = md->lock_x ? 0.0 : s[3];
    ds[1] = md->lock_y ? 0.0 : s[4];
    ds[2] = md->lock_theta ? 0.0 : s[5];
    ds[3] = md->lock_x ? 0.0 : (w.Fx + md->disturbance_fx - c * s[3]) / md->m;
    ds[4] = md->lock_y ? 0.0 : (w.Fy + md->disturbance_fy - c * s[4]) / md->m;
    ds[5] = md->lock_theta ? 0.0 : w.Mz / md->J;
}

/* The derivative at s with the switches of `mode` (NULL: of the state), recording the state's in `seen`. */
static void rhs_mode(const ModelData *md, const double s[AIRJET_N_STATES], long cell,
                     const ThrustPattern *mode, ThrustPattern *seen, double ds[AIRJET_N_STATES]) {
    motion(md, s, airjet_thrust_mode(md, s, cell, mode, seen, -1), ds);
}

void airjet_rhs(const ModelData *md, const double s[AIRJET_N_STATES], long cell,
                double ds[AIRJET_N_STATES]) {
    rhs_mode(md, s, cell, NULL, NULL, ds);
}

/* Dormand and Prince (1980), coefficients as in Hairer, Norsett and Wanner. */
static const double A21 = 1.0 / 5;
static const double A31 = 3.0 / 40, A32 = 9.0 / 40;
static const double A41 = 44.0 / 45, A42 = -56.0 / 15, A43 = 32.0 / 9;
static const double A51 = 19372.0 / 6561, A52 = -25360.0 / 2187, A53 = 64448.0 / 6561,
                    A54 = -212.0 / 729;
static const double A61 = 9017.0 / 3168, A62 = -355.0 / 33, A63 = 46732.0 / 5247,
                    A64 = 49.0 / 176, A65 = -5103.0 / 18656;
static const double B1 = 35.0 / 384, B3 = 500.0 / 1113, B4 = 125.0 / 192, B5 = -2187.0 / 6784,
                    B6 = 11.0 / 84;
/* E = B (5th order) - B* (4th order) */
static const double E1 = 71.0 / 57600, E3 = -71.0 / 16695, E4 = 71.0 / 1920,
                    E5 = -17253.0 / 339200, E6 = 22.0 / 525, E7 = -1.0 / 40;

#define NS AIRJET_N_STATES

/* Dense output of order 4 (the interpolant of ode45 and of scipy's RK45):
 * y(t + th h) = y + h sum_j th^(j+1) sum_i k_i P[i][j]. */
static const double P[7][4] = {
    {1.0, -8048581381.0 / 2820520608, 8663915743.0 / 2820520608, -12715105075.0 / 11282082432},
    {0, 0, 0, 0},
    {0, 131558114200.0 / 32700410799, -68118460800.0 / 10900136933, 87487479700.0 / 32700410799},
    {0, -1754552775.0 / 470086768, 14199869525.0 / 1410260304, -10690763975.0 / 1880347072},
    {0, 127303824393.0 / 49829197408, -318862633887.0 / 49829197408, 701980252875.0 / 199316789632},
    {0, -282668133.0 / 205662961, 2019193451.0 / 616988883, -1453857185.0 / 822651844},
    {0, 40617522.0 / 29380423, -110615467.0 / 29380423, 69997945.0 / 29380423}};

typedef struct {
    const double *y; /* the state at the step's start */
    double q[4][NS], h;
} Dense;

static void dense_make(Dense *D, const double *y, double h, const double *k[7]) {
    D->y = y;
    D->h = h;
    for (int j = 0; j < 4; j++)
        for (int i = 0; i < NS; i++) {
            double q = 0;
            for (int r = 0; r < 7; r++) q += k[r][i] * P[r][j];
            D->q[j][i] = q;
        }
}

static void dense_eval(const Dense *D, double th, double out[NS]) {
    for (int i = 0; i < NS; i++)
        out[i] = D->y[i] + D->h * th * (D->q[0][i] + th * (D->q[1][i] + th * (D->q[2][i] + th * D->q[3][i])));
}

/* 1 if a switch of nozzle i frozen in `mode` has another value in `seen`, the mode's continuation at
 * a later state (airjet_thrust_frozen). */
static int nozzle_changed(const ThrustPattern *mode, const ThrustPattern *seen, int i) {
    if (mode->active[i] != seen->active[i]) return 1;
    if (!mode->active[i]) return 0;
    if (mode->covered[i] != seen->covered[i]) return 1;
    if (mode->covered[i]) return 0;
    if (mode->below[i] != seen->below[i] || mode->above[i] != seen->above[i] || mode->order[i] != seen->order[i])
        return 1;
    /* the faces wet in the mode: their switches in the mode's continuation (defined on the frozen span,
     * whether the face is still wet or not) */
    const uint64_t wet = mode->wet[i];
    return (wet & ((mode->main[i] ^ seen->cmain[i]) | (mode->in_reach[i] ^ seen->creach[i]) |
                   (mode->push[i] ^ seen->cpush[i]))) != 0;
}

/* Event location: the located instant (fraction of the step) is at most a step's 1e-10 after the
 * switch's (the end of the final bracket, where the switch has its new value). */
#define EVENT_TOL 1e-10

/* Narrow a flip of switch (kind, i, n), frozen at `old`, between the step's start and the fraction
 * `seen` of the step (its state ys_seen on the dense output), down to [0, *best]: *best becomes its
 * located instant if it flips before *best. */
static void locate_one(const ModelData *md, const Dense *D, const double ys_seen[NS], double seen,
                       const ThrustPattern *mode, int kind, int i, int n, int old, double *best) {
    double ys[NS], glo, ghi, g;
    double lo = 0, hi = seen;
    int v = airjet_switch_value(md, ys_seen, mode, kind, i, n, &ghi);
    if (v < 0 || v == old) return; /* not flipped there after all */
    if (airjet_switch_value(md, D->y, mode, kind, i, n, &glo) != old) return; /* not frozen as the state has it */
    if (*best < seen) { /* only a flip before the earliest one found so far matters */
        dense_eval(D, *best, ys);
        v = airjet_switch_value(md, ys, mode, kind, i, n, &g);
        if (v < 0 || v == old) return;
        hi = *best, ghi = g;
    }
    int side = 0;
    for (int it = 0; it < 200 && hi - lo > EVENT_TOL; it++) {
        double th = lo + (hi - lo) * glo / (glo - ghi); /* regula falsi on g */
        if (it >= 100 || !(th > lo && th < hi)) th = 0.5 * (lo + hi);
        dense_eval(D, th, ys);
        v = airjet_switch_value(md, ys, mode, kind, i, n, &g);
        if (v < 0 || v == old) {
            lo = th, glo = g;
            if (side < 0) ghi *= 0.5; /* Illinois: the end kept twice weighs half */
            side = -1;
        } else {
            hi = th, ghi = g;
            if (side > 0) glo *= 0.5;
            side = 1;
        }
    }
    *best = hi;
}

/* The earliest flip of a frozen switch of nozzle i before the fraction `at` of the step, where the
 * state is yn and the mode's continuation `seen`, narrowed into *best. */
static void locate_nozzle(const ModelData *md, const Dense *D, const double yn[NS], double at,
                          const ThrustPattern *mode, const ThrustPattern *seen, int i, double *best) {
    if (mode->active[i] != seen->active[i] || mode->covered[i] != seen->covered[i]) {
        /* the nozzle came into or left the reach band, or its centre got covered or uncovered:
         * the state does not record the rest of its switches, so try each frozen one */
        locate_one(md, D, yn, at, mode, AIRJET_SWITCH_ACTIVE, i, 0, mode->active[i], best);
        if (!mode->active[i]) return;
        locate_one(md, D, yn, at, mode, AIRJET_SWITCH_COVERED, i, 0, mode->covered[i], best);
        if (mode->covered[i]) return;
        const int nf = md->N < 3 ? 3 : md->N > AIRJET_MAX_FACES ? AIRJET_MAX_FACES : md->N;
        for (int n = 0; n < nf; n++) {
            const uint64_t bit = (uint64_t)1 << n;
            locate_one(md, D, yn, at, mode, AIRJET_SWITCH_BELOW, i, n, (mode->below[i] & bit) != 0, best);
            locate_one(md, D, yn, at, mode, AIRJET_SWITCH_ABOVE, i, n, (mode->above[i] & bit) != 0, best);
            locate_one(md, D, yn, at, mode, AIRJET_SWITCH_ORDER, i, n, (mode->order[i] & bit) != 0, best);
            if (!(mode->wet[i] & bit)) continue;
            locate_one(md, D, yn, at, mode, AIRJET_SWITCH_MAIN, i, n, (mode->main[i] & bit) != 0, best);
            locate_one(md, D, yn, at, mode, AIRJET_SWITCH_REACH, i, n, (mode->in_reach[i] & bit) != 0, best);
            locate_one(md, D, yn, at, mode, AIRJET_SWITCH_PUSH, i, n, (mode->push[i] & bit) != 0, best);
        }
        return;
    }
    const uint64_t wet = mode->wet[i];
    const uint64_t db = mode->below[i] ^ seen->below[i], da = mode->above[i] ^ seen->above[i];
    const uint64_t dor = mode->order[i] ^ seen->order[i];
    const uint64_t dm = wet & (mode->main[i] ^ seen->cmain[i]), dr = wet & (mode->in_reach[i] ^ seen->creach[i]);
    const uint64_t dp = wet & (mode->push[i] ^ seen->cpush[i]);
    const struct {
        uint64_t diff, frozen;
        int kind;
    } sw[] = {{db, mode->below[i], AIRJET_SWITCH_BELOW},   {da, mode->above[i], AIRJET_SWITCH_ABOVE},
              {dor, mode->order[i], AIRJET_SWITCH_ORDER},  {dm, mode->main[i], AIRJET_SWITCH_MAIN},
              {dr, mode->in_reach[i], AIRJET_SWITCH_REACH}, {dp, mode->push[i], AIRJET_SWITCH_PUSH}};
    for (size_t k = 0; k < sizeof(sw) / sizeof(sw[0]); k++)
        for (int n = 0; n < AIRJET_MAX_FACES; n++)
            if (sw[k].diff >> n & 1) locate_one(md, D, yn, at, mode, sw[k].kind, i, n, (int)(sw[k].frozen >> n & 1), best);
}

/* The jump of the acceleration (x, y, theta) from a jump of the thrust. */
static void accel_jump(const ModelData *md, Wrench frozen, Wrench state, double da[3]) {
    da[0] = md->lock_x ? 0.0 : (state.Fx - frozen.Fx) / md->m;
    da[1] = md->lock_y ? 0.0 : (state.Fy - frozen.Fy) / md->m;
    da[2] = md->lock_theta ? 0.0 : (state.Mz - frozen.Mz) / md->J;
}

/* The stage of a step with every switch frozen in `mode` (the fast path; `cont`: see airjet_thrust_frozen). */
static void rhs_frozen(const ModelData *md, const double s[AIRJET_N_STATES], long cell, const ThrustPattern *mode,
                       ThrustPattern *cont, double ds[AIRJET_N_STATES]) {
    motion(md, s, airjet_thrust_frozen(md, s, cell, mode, cont), ds);
}

/* The Dormand-Prince stages 2-7 of a step of size h from y (k[0] = f(y) given): yn, the new
 * state, and its derivative in k[6].  `mode`: the switches frozen over the step (NULL: the
 * state's own at every stage, as ode45); `seen`: where the mode's continuation at yn is recorded. */
static void dopri_step(const ModelData *md, const double y[NS], double h, long cell, const ThrustPattern *mode,
                       ThrustPattern *seen, double k[7][NS], double yn[NS]) {
    double yt[NS];
    for (int i = 0; i < NS; i++) yt[i] = y[i] + h * A21 * k[0][i];
    if (mode) rhs_frozen(md, yt, cell, mode, NULL, k[1]); else rhs_mode(md, yt, cell, NULL, NULL, k[1]);
    for (int i = 0; i < NS; i++) yt[i] = y[i] + h * (A31 * k[0][i] + A32 * k[1][i]);
    if (mode) rhs_frozen(md, yt, cell, mode, NULL, k[2]); else rhs_mode(md, yt, cell, NULL, NULL, k[2]);
    for (int i = 0; i < NS; i++) yt[i] = y[i] + h * (A41 * k[0][i] + A42 * k[1][i] + A43 * k[2][i]);
    if (mode) rhs_frozen(md, yt, cell, mode, NULL, k[3]); else rhs_mode(md, yt, cell, NULL, NULL, k[3]);
    for (int i = 0; i < NS; i++)
        yt[i] = y[i] + h * (A51 * k[0][i] + A52 * k[1][i] + A53 * k[2][i] + A54 * k[3][i]);
    if (mode) rhs_frozen(md, yt, cell, mode, NULL, k[4]); else rhs_mode(md, yt, cell, NULL, NULL, k[4]);
    for (int i = 0; i < NS; i++)
        yt[i] = y[i] + h * (A61 * k[0][i] + A62 * k[1][i] + A63 * k[2][i] + A64 * k[3][i] + A65 * k[4][i]);
    if (mode) rhs_frozen(md, yt, cell, mode, NULL, k[5]); else rhs_mode(md, yt, cell, NULL, NULL, k[5]);
    for (int i = 0; i < NS; i++)
        yn[i] = y[i] + h * (B1 * k[0][i] + B3 * k[2][i] + B4 * k[3][i] + B5 * k[4][i] + B6 * k[5][i]);
    if (mode) rhs_frozen(md, yn, cell, mode, seen, k[6]); else rhs_mode(md, yn, cell, NULL, NULL, k[6]);
}

/* The embedded error estimate of component i. */
static double dopri_error(double k[7][NS], double h, int i) {
    return h * (E1 * k[0][i] + E3 * k[2][i] + E4 * k[3][i] + E5 * k[4][i] + E6 * k[5][i] + E7 * k[6][i]);
}

/* 1 if the trial state or its derivative is not finite (fmax drops a NaN, so the error norm alone can
 * look fine while they are not), with the message. */
static int not_finite(const ModelData *md, double err, const double yn[NS], double k[7][NS], double h,
                      double t, char *msg, size_t len) {
    int finite = isfinite(err);
    for (int i = 0; i < NS; i++) finite = finite && isfinite(yn[i]) && isfinite(k[6][i]);
    if (finite) return 0;
    snprintf(msg, len,
             "integrator: the state became non-finite in a step of h = %g s from t = %.17g s "
             "(right-hand side at the step's start: dvx/dt = %g, dvy/dt = %g m/s^2, domega/dt = %g "
             "rad/s^2; disturbance_fx = %g N, disturbance_fy = %g N): an input or parameter drives "
             "the model out of the floating-point range",
             h, t, k[0][3], k[0][4], k[0][5], md->disturbance_fx, md->disturbance_fy);
    return 1;
}

/* The state in a failure message: where it happened. */
static void describe_state(const double y[NS], char *out, size_t len) {
    snprintf(out, len, "(x, y, theta) = (%.9g mm, %.9g mm, %.9g rad), (vx, vy, omega) = (%.9g mm/s, %.9g mm/s, "
             "%.9g rad/s)", 1e3 * y[0], 1e3 * y[1], y[2], 1e3 * y[3], 1e3 * y[4], y[5]);
}

/* The step's bounds: 1 (with the message) past max_steps or below the resolution of time. */
static int step_bounds(const ModelData *md, int steps, double h, double t, double t_end, const double y[NS],
                       char *msg, size_t len) {
    char where[256];
    if (steps > md->max_steps) {
        describe_state(y, where, sizeof(where));
        snprintf(msg, len, "integrator: more than max_steps = %d steps before t = %.9g s, stopped at t = %.17g s, %s",
                 md->max_steps, t_end, t, where);
        return 1;
    }
    if (h <= 16 * DBL_EPSILON * fmax(fabs(t), 1.0)) {
        describe_state(y, where, sizeof(where));
        snprintf(msg, len, "integrator: step size underflow (h = %g s) at t = %.17g s, %s", h, t, where);
        return 1;
    }
    return 0;
}

/* The trial step from t with the proposal h_prop: to t_end when it reaches it (or falls short of it by 1e-12 of the
 * span; *last is then 1), the proposal otherwise. */
static double trial_step(double h_prop, double t, double t_end, double span, int *last) {
    *last = t + h_prop >= t_end || t_end - (t + h_prop) <= 1e-12 * span;
    return *last ? t_end - t : h_prop;
}

/* The next proposal after a rejected step of size h and error norm err > 1 (ode45's controller). */
static double rejected_step(double h, double err) { return h * fmax(0.2, 0.9 * pow(err, -0.2)); }

/* The next proposal after an accepted step of size h, factor fac (step_factor): a step shortened to land on
 * t_end (last) says nothing against the proposal it was cut from. */
static double accepted_step(double h_prop, double h, double fac, int last) {
    return (last && fac >= 1.0) ? fmax(h_prop, h * fac) : h * fac;
}

/* The step-size factor after an accepted step of error norm err (ode45's controller). */
static double step_factor(double err, int last_rejected) {
    double fac = err > 0 ? 0.9 * pow(err, -0.2) : 5.0;
    fac = fmin(5.0, fmax(0.2, fac));
    return last_rejected ? fmin(1.0, fac) : fac;
}

/* paper-ode45: ode45's error norm max_i |e_i| / max(atol, rtol max(|y_i|, |yn_i|)), the switches stepped
 * over.  Inside one failure cell from md->time to t_end (no cell edge inside). */
static int integrate_ode45(ModelData *md, double t_end, long cell, int *steps, char *msg, size_t len) {
    double *y = md->s;
    double k[7][NS], yn[NS];
    double t = md->time;
    const double span = t_end - t;
    double h_prop = md->h > 0 ? md->h : fmin(span, 1e-3);
    const double rtol = md->tol_used, atol = md->atol;
    int last_rejected = 0;

    rhs_mode(md, y, cell, NULL, NULL, k[0]);
    md->n_rhs += 1;
    while (t < t_end) {
        int last;
        const double h = trial_step(h_prop, t, t_end, span, &last);
        if (step_bounds(md, ++*steps, h, t, t_end, y, msg, len)) return 1;
        dopri_step(md, y, h, cell, NULL, NULL, k, yn);
        md->n_rhs += 6;
        double err = 0;
        for (int i = 0; i < NS; i++)
            err = fmax(err, fabs(dopri_error(k, h, i)) / fmax(atol, rtol * fmax(fabs(y[i]), fabs(yn[i]))));
        if (not_finite(md, err, yn, k, h, t, msg, len)) return 1;
        if (err <= 1.0) {
            const double fac = step_factor(err, last_rejected);
            last_rejected = 0;
            md->n_accepted += 1;
            t = last ? t_end : t + h;
            memcpy(y, yn, sizeof(yn));
            h_prop = accepted_step(h_prop, h, fac, last);
            memcpy(k[0], k[6], sizeof(k[6])); /* first same as last */
        } else {
            md->n_rejected += 1;
            h_prop = rejected_step(h, err);
            last_rejected = 1;
        }
    }
    md->h = h_prop;
    md->time = t_end;
    return 0;
}

/*
 * switch-located: the error norm.  Positions and the orientation (times R, an arc on the object's
 * rim) count as they are, velocities times ERROR_HORIZON: a velocity error e moves the part by
 * e ERROR_HORIZON over that time, the scale on which a controller samples and corrects (ten periods).
 */
#ifndef ERROR_HORIZON
#define ERROR_HORIZON 0.1
#endif

static double located_norm(const ModelData *md, const double e[NS]) {
    const double pos = fmax(fmax(fabs(e[0]), fabs(e[1])), md->R * fabs(e[2]));
    const double vel = fmax(fmax(fabs(e[3]), fabs(e[4])), md->R * fabs(e[5]));
    return fmax(pos, ERROR_HORIZON * vel);
}

/* A flip is located, and the step ends just after it, when stepping over it would cost more than EVENT_TAU
 * times the tolerance; smaller flips are stepped over, their jump taken into the next right-hand side. */
#ifndef EVENT_TAU
#define EVENT_TAU 0.25
#endif
/* A flip less than this after the step's start (s) is stepped over: the jump acts a nanosecond too
 * long at most, and an integration that slides along a switch or chatters across it cannot stall there. */
#ifndef EVENT_MIN_ADVANCE
#define EVENT_MIN_ADVANCE 1e-9
#endif

/* A bound on the error of stepping over a flip (in the norm's metres) whose jump of the acceleration
 * stays within da over the step of size h: the velocity falls short by at most da h, the position by
 * da h^2 / 2. */
static double flip_error(const ModelData *md, const double da[3], double h) {
    double e[NS];
    for (int c = 0; c < 3; c++) {
        e[c + 3] = fabs(da[c]) * h;
        e[c] = 0.5 * fabs(da[c]) * h * h;
    }
    return located_norm(md, e);
}

/* The earliest flip that matters, as a fraction of the step (> 1: none; else yn is moved to the state
 * just after it), among the frozen switches of the open nozzles that flipped within the step (mode at
 * its start, cont its continuation at its end).  The switches are compared at the step's middle too, on
 * the dense output, so that a switch that flips and flips back within one step (a part turning around
 * just beyond a jet's edge) is not missed; *n_changed counts the nozzles whose switches changed. */
static double first_flip(const ModelData *md, const ThrustPattern *mode, const ThrustPattern *cont, long cell,
                         const double y[NS], double yn[NS], double h, double k[7][NS], double tol,
                         int *n_changed) {
    double th_first = 2, ymid[NS];
    Dense D;
    const double *kk[7] = {k[0], k[1], k[2], k[3], k[4], k[5], k[6]};
    dense_make(&D, y, h, kk);
    dense_eval(&D, 0.5, ymid);
    ThrustPattern mid;
    airjet_thrust_frozen(md, ymid, cell, mode, &mid);
    for (int i = 0; i < AIRJET_N_NOZZLES; i++) {
        if (md->valve[i] == 0) continue;
        const int at_end = nozzle_changed(mode, cont, i), at_mid = nozzle_changed(mode, &mid, i);
        if (!at_end && !at_mid) continue;
        *n_changed += at_end;
        /* where the flip was seen first (the middle, then the end): a flip whose jump there, doubled over
         * the whole step, costs less than the threshold is stepped over without locating it */
        for (int where = 0; where < 2; where++) {
            if (!(where == 0 ? at_mid : at_end)) continue;
            const ThrustPattern *seen = where == 0 ? &mid : cont;
            const double *ys = where == 0 ? ymid : yn;
            double da[3], bound[3];
            accel_jump(md, seen->w[i], airjet_thrust_mode(md, ys, cell, NULL, NULL, i), da);
            for (int c = 0; c < 3; c++) bound[c] = 2 * da[c];
            if (flip_error(md, bound, h) <= EVENT_TAU * tol) continue;
            double th = 2;
            locate_nozzle(md, &D, ys, where == 0 ? 0.5 : 1.0, mode, seen, i, &th);
            if (th > 1) continue;
            if (th < th_first && th * h > EVENT_MIN_ADVANCE) th_first = th;
            break;
        }
    }
    if (th_first <= 1) dense_eval(&D, th_first, yn); /* the state just after the flip */
    return th_first;
}

/* switch-located, inside one failure cell from md->time to t_end (no cell edge inside). */
static int integrate_located(ModelData *md, double t_end, long cell, int *steps, char *msg, size_t len) {
    double *y = md->s;
    double k[7][NS], yn[NS];
    double t = md->time;
    const double span = t_end - t;
    double h_prop = md->h > 0 ? md->h : fmin(span, 1e-3);
    const double tol = md->tol_used;
    int last_rejected = 0;
    /* the switches frozen over a step (mode, recorded at its start) and their continuation at its end */
    ThrustPattern patterns[2];
    ThrustPattern *mode = &patterns[0], *cont = &patterns[1];

    rhs_mode(md, y, cell, NULL, mode, k[0]);
    md->n_rhs += 1;
    while (t < t_end) {
        int last;
        const double h = trial_step(h_prop, t, t_end, span, &last);
        if (step_bounds(md, ++*steps, h, t, t_end, y, msg, len)) return 1;
        dopri_step(md, y, h, cell, mode, cont, k, yn);
        md->n_rhs += 6;
        double e[NS];
        for (int i = 0; i < NS; i++) e[i] = dopri_error(k, h, i);
        const double err = located_norm(md, e) / tol;
        if (not_finite(md, err, yn, k, h, t, msg, len)) return 1;
        if (err > 1.0) {
            md->n_rejected += 1;
            h_prop = rejected_step(h, err);
            last_rejected = 1;
            continue;
        }
        const double fac = step_factor(err, last_rejected);
        last_rejected = 0;
        md->n_accepted += 1;
        int n_changed = 0;
        const double th = first_flip(md, mode, cont, cell, y, yn, h, k, tol, &n_changed);
        if (th <= 1) { /* the step ends just after the flip (yn moved there) */
            t += th * h;
            md->n_events += 1;
            h_prop = h * fac;
        } else {
            t = last ? t_end : t + h;
            h_prop = accepted_step(h_prop, h, fac, last);
        }
        memcpy(y, yn, sizeof(yn));
        if (n_changed || th <= 1) { /* on from here with the state's own switches */
            rhs_mode(md, y, cell, NULL, cont, k[0]);
            md->n_rhs += 1;
            ThrustPattern *tmp = mode;
            mode = cont, cont = tmp;
        } else {
            memcpy(k[0], k[6], sizeof(k[6])); /* first same as last: the switches are the mode's */
        }
    }
    md->h = h_prop;
    md->time = t_end;
    return 0;
}

static int integrate_cell(ModelData *md, double t_end, long cell, int *steps, char *msg, size_t len) {
    return md->numerics == AIRJET_NUMERICS_PAPER_ODE45 ? integrate_ode45(md, t_end, cell, steps, msg, len)
                                                         : integrate_located(md, t_end, cell, steps, msg, len);
}

/* switch-located: the integration's clock, in ticks of 2^-36 s (15 ps; whole ticks up to t = 2^16 s).  A
 * communication point is rounded to it, so masters whose clocks differ in the last bits (libcosim's integer
 * nanoseconds, a sum of floats, k times the period) give the same trajectory: a switch located to 1e-10 of a
 * step would otherwise move with each ulp of a step's span.  The part moves less than 1e-12 m in half a
 * tick; the FMU's time stays the master's. */
#define CLOCK_TICKS_PER_SECOND 68719476736.0 /* 2^36 */
static double clock_tick(double t) { return nearbyint(t * CLOCK_TICKS_PER_SECOND) / CLOCK_TICKS_PER_SECOND; }

static int advance_cells(ModelData *md, double t_end, char *msg, size_t len) {
    int steps = 0;
    if (md->failure_probability <= 0) return integrate_cell(md, t_end, 0, &steps, msg, len);
    while (md->time < t_end) {
        const long cell = airjet_cell_of(md->time, md->failure_period);
        double edge = (double)(cell + 1) * md->failure_period;
        if (edge >= t_end || t_end - edge <= 1e-9 * md->failure_period) edge = t_end;
        if (integrate_cell(md, edge, cell, &steps, msg, len)) return 1;
    }
    return 0;
}

int airjet_advance(ModelData *md, double t_end, char *msg, size_t len) {
    md->outputs_valid = 0;
    if (t_end - md->time <= 16 * DBL_EPSILON * fmax(fabs(md->time), 1.0)) {
        /* below the resolution of time: the state cannot change measurably */
        md->time = t_end;
        return 0;
    }
    if (md->numerics == AIRJET_NUMERICS_PAPER_ODE45) return advance_cells(md, t_end, msg, len);
    const double t_start = md->time, t_end_tick = clock_tick(t_end);
    md->time = clock_tick(t_start);
    if (t_end_tick > md->time && advance_cells(md, t_end_tick, msg, len)) {
        md->time = t_start;
        return 1;
    }
    md->time = t_end;
    return 0;
}
