/*
 * Eqs. (6)-(7): the object's motion under thrust, viscous force and the
 * external disturbance, integrated between two communication instants with an
 * adaptive Dormand-Prince 5(4) pair (the method of MATLAB's ode45, which the
 * seed paper uses between samples).
 *
 * The failure pattern is piecewise constant on a time grid of period
 * failure_period, so the integration restarts at each cell edge.  Inside a
 * cell the thrust still jumps where a switch of eqs. (3)-(4) flips (a nozzle's
 * centre becomes covered or uncovered, a wet face's point P crosses d = 0 or
 * the reach), and its slope jumps where a face's end crosses an edge of a
 * nozzle's opening.  By default the step-size control absorbs them, as it
 * always has.  With the parameter event_location (experimental) the
 * integrator locates them: each trial step is taken with the switches
 * frozen as they are at its start (ThrustPattern, thrust.c), so the
 * right-hand side is smooth within the step and the error estimate sound; the
 * switches are checked at the step's end; the flips whose jump matters at the
 * tolerance are located on the step's dense output (regula falsi, Illinois),
 * and the step is taken again from its start to just after the earliest one,
 * where the integration restarts with the new switches; the others are stepped
 * over, their jump taken into the next right-hand side.
 */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model.h"

static void rhs_mode(const ModelData *md, const double s[AIRJET_N_STATES], long cell,
                     const ThrustPattern *mode, ThrustPattern *seen, double ds[AIRJET_N_STATES]) {
    Wrench w = airjet_thrust_mode(md, s, cell, mode, seen, -1);
    const double c = md->K * md->eta; /* eq. (6) */
    ds[0] = md->lock_x ? 0.0 : s[3];
    ds[1] = md->lock_y ? 0.0 : s[4];
    ds[2] = md->lock_theta ? 0.0 : s[5];
    ds[3] = md->lock_x ? 0.0 : (w.Fx + md->disturbance_fx - c * s[3]) / md->m;
    ds[4] = md->lock_y ? 0.0 : (w.Fy + md->disturbance_fy - c * s[4]) / md->m;
    ds[5] = md->lock_theta ? 0.0 : w.Mz / md->J;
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

/* 1 if a switch of nozzle i frozen in `mode` has another value in `seen`. */
static int nozzle_changed(const ThrustPattern *mode, const ThrustPattern *seen, int i) {
    if (mode->active[i] != seen->active[i]) return 1;
    if (!mode->active[i]) return 0;
    if (mode->covered[i] != seen->covered[i]) return 1;
    if (mode->covered[i]) return 0;
    if (mode->below[i] != seen->below[i] || mode->above[i] != seen->above[i] || mode->order[i] != seen->order[i])
        return 1;
    const uint64_t wet = mode->wet[i] & seen->wet[i];
    return (wet & ((mode->main[i] ^ seen->main[i]) | (mode->in_reach[i] ^ seen->in_reach[i]) |
                   (mode->push[i] ^ seen->push[i]))) != 0;
}

/* Event location: the located instant (fraction of the step) is at most a step's 1e-10 after the
 * switch's (the end of the final bracket, where the switch has its new value). */
#define EVENT_TOL 1e-10
/* A step planned to end just after a flip seen in an earlier step ends this fraction later
 * (the flip moves a little with the switches flipped before it). */
#define EVENT_MARGIN 0.01

/* Narrow the first flip of switch (kind, i, n), frozen at `old`, over the step, down to
 * [0, *best]: *best becomes its located instant if it flips before *best. */
static void locate_one(const ModelData *md, const Dense *D, const double yn[NS], int kind, int i, int n,
                       int old, double *best) {
    double ys[NS], glo, ghi, g;
    double lo = 0, hi = 1;
    int v = airjet_switch_value(md, yn, kind, i, n, &ghi);
    if (v < 0 || v == old) return; /* not flipped at the end after all */
    if (airjet_switch_value(md, D->y, kind, i, n, &glo) != old) return; /* not frozen as the state has it */
    if (*best <= 1) { /* only a flip before the earliest one found so far matters */
        dense_eval(D, *best, ys);
        v = airjet_switch_value(md, ys, kind, i, n, &g);
        if (v < 0 || v == old) return;
        hi = *best, ghi = g;
    }
    int side = 0;
    for (int it = 0; it < 200 && hi - lo > EVENT_TOL; it++) {
        double th = lo + (hi - lo) * glo / (glo - ghi); /* regula falsi on g */
        if (it >= 100 || !(th > lo && th < hi)) th = 0.5 * (lo + hi);
        dense_eval(D, th, ys);
        v = airjet_switch_value(md, ys, kind, i, n, &g);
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

/* The earliest flip in the step of a frozen switch of nozzle i, narrowed into *best. */
static void locate_nozzle(const ModelData *md, const Dense *D, const double yn[NS], const ThrustPattern *mode,
                          const ThrustPattern *seen, int i, double *best) {
    if (mode->active[i] != seen->active[i] || mode->covered[i] != seen->covered[i]) {
        /* the nozzle came into or left the reach band, or its centre got covered or uncovered:
         * the state does not record the rest of its switches, so try each frozen one */
        locate_one(md, D, yn, AIRJET_SWITCH_ACTIVE, i, 0, mode->active[i], best);
        if (!mode->active[i]) return;
        locate_one(md, D, yn, AIRJET_SWITCH_COVERED, i, 0, mode->covered[i], best);
        if (mode->covered[i]) return;
        const int nf = md->N < 3 ? 3 : md->N > AIRJET_MAX_FACES ? AIRJET_MAX_FACES : md->N;
        for (int n = 0; n < nf; n++) {
            const uint64_t bit = (uint64_t)1 << n;
            locate_one(md, D, yn, AIRJET_SWITCH_BELOW, i, n, (mode->below[i] & bit) != 0, best);
            locate_one(md, D, yn, AIRJET_SWITCH_ABOVE, i, n, (mode->above[i] & bit) != 0, best);
            locate_one(md, D, yn, AIRJET_SWITCH_ORDER, i, n, (mode->order[i] & bit) != 0, best);
            if (!(mode->wet[i] & bit)) continue;
            locate_one(md, D, yn, AIRJET_SWITCH_MAIN, i, n, (mode->main[i] & bit) != 0, best);
            locate_one(md, D, yn, AIRJET_SWITCH_REACH, i, n, (mode->in_reach[i] & bit) != 0, best);
            locate_one(md, D, yn, AIRJET_SWITCH_PUSH, i, n, (mode->push[i] & bit) != 0, best);
        }
        return;
    }
    const uint64_t wet = mode->wet[i] & seen->wet[i];
    const uint64_t db = mode->below[i] ^ seen->below[i], da = mode->above[i] ^ seen->above[i];
    const uint64_t dor = mode->order[i] ^ seen->order[i];
    const uint64_t dm = wet & (mode->main[i] ^ seen->main[i]), dr = wet & (mode->in_reach[i] ^ seen->in_reach[i]);
    const uint64_t dp = wet & (mode->push[i] ^ seen->push[i]);
    const struct {
        uint64_t diff, frozen;
        int kind;
    } sw[] = {{db, mode->below[i], AIRJET_SWITCH_BELOW},   {da, mode->above[i], AIRJET_SWITCH_ABOVE},
              {dor, mode->order[i], AIRJET_SWITCH_ORDER},  {dm, mode->main[i], AIRJET_SWITCH_MAIN},
              {dr, mode->in_reach[i], AIRJET_SWITCH_REACH}, {dp, mode->push[i], AIRJET_SWITCH_PUSH}};
    for (size_t k = 0; k < sizeof(sw) / sizeof(sw[0]); k++)
        for (int n = 0; n < AIRJET_MAX_FACES; n++)
            if (sw[k].diff >> n & 1) locate_one(md, D, yn, sw[k].kind, i, n, (int)(sw[k].frozen >> n & 1), best);
}

/*
 * Which switches to locate.  Stepping over a flip at fraction th of a step of size h leaves the
 * error of having used the frozen switches over the rest of the step: in the velocity the
 * integral of the jump da of the acceleration over span = (1 - th) h, in the position its
 * double integral.  From da just after the flip, halfway to the step's end and at the end
 * (Simpson's rule for the first, the largest for the second), in units of the tolerance:
 *     max(span (|da+| + 4 |da_mid| + |da1|) / 6 / tol_v, span^2 / 2 max|da| / tol_x).
 * The earliest flip is located when the sum over the nozzles whose switches flipped exceeds
 * EVENT_TAU; the others are stepped over, their jump taken into the next right-hand side.
 */
#define EVENT_TAU 0.5

/* The jump of the acceleration (x, y, theta) from a jump of the thrust. */
static void accel_jump(const ModelData *md, Wrench frozen, Wrench state, double da[3]) {
    da[0] = md->lock_x ? 0.0 : (state.Fx - frozen.Fx) / md->m;
    da[1] = md->lock_y ? 0.0 : (state.Fy - frozen.Fy) / md->m;
    da[2] = md->lock_theta ? 0.0 : (state.Mz - frozen.Mz) / md->J;
}

static double jump_measure(const double da_flip[3], const double da_mid[3], const double da_end[3],
                           const double yn[NS], double span, double rtol, double atol) {
    double est = 0;
    for (int k = 0; k < 3; k++) {
        const double sv = fmax(atol, rtol * fabs(yn[k + 3])), sp = fmax(atol, rtol * fabs(yn[k]));
        const double a = fabs(da_flip[k]), m = fabs(da_mid[k]), b = fabs(da_end[k]);
        est = fmax(est, fmax(span * (a + 4 * m + b) / 6 / sv, 0.5 * span * span * fmax(a, fmax(m, b)) / sp));
    }
    return est;
}

/* Integrate inside one failure cell from md->time to t_end (no cell edge inside). */
static int integrate_cell(ModelData *md, double t_end, long cell, int *steps, char *msg,
                          size_t len) {
    double *y = md->s;
    double k1[NS], k2[NS], k3[NS], k4[NS], k5[NS], k6[NS], k7[NS], yt[NS], yn[NS];
    double t = md->time;
    const double span = t_end - t;
    /* h_prop: the step-size controller's proposal, kept across calls in md->h */
    double h_prop = md->h > 0 ? md->h : fmin(span, 1e-3);
    const double rtol = md->rtol_used, atol = md->atol;
    int last_rejected = 0;
    int event_step = 0;   /* 1: the step being tried ends just after an event */
    double h_resume = 0;  /* the step proposal before that event */
    double planned[AIRJET_N_NOZZLES]; /* instants of the flips still ahead that the last cut step saw */
    int n_planned = 0;
    /* event location: the switches frozen over a step (mode) and those seen at its end */
    const int events = md->event_location;
    ThrustPattern patterns[2];
    ThrustPattern *mode = events ? &patterns[0] : NULL, *seen = events ? &patterns[1] : NULL;

    rhs_mode(md, y, cell, NULL, mode, k1);
    md->n_rhs += 1;
    while (t < t_end) {
        if (++*steps > md->max_steps) {
            snprintf(msg, len,
                     "integrator: more than max_steps = %d steps between t = %.9g s and %.9g s",
                     md->max_steps, t, t_end);
            return 1;
        }
        double h = h_prop;
        int last = 0;
        if (t + h >= t_end || t_end - (t + h) <= 1e-12 * span) {
            h = t_end - t;
            last = 1;
        }
        if (h <= 16 * DBL_EPSILON * fmax(fabs(t), 1.0)) {
            snprintf(msg, len, "integrator: step size underflow (h = %g s) at t = %.17g s", h, t);
            return 1;
        }
        for (int i = 0; i < NS; i++) yt[i] = y[i] + h * A21 * k1[i];
        rhs_mode(md, yt, cell, mode, NULL, k2);
        for (int i = 0; i < NS; i++) yt[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]);
        rhs_mode(md, yt, cell, mode, NULL, k3);
        for (int i = 0; i < NS; i++) yt[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
        rhs_mode(md, yt, cell, mode, NULL, k4);
        for (int i = 0; i < NS; i++)
            yt[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
        rhs_mode(md, yt, cell, mode, NULL, k5);
        for (int i = 0; i < NS; i++)
            yt[i] = y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] +
                                A65 * k5[i]);
        rhs_mode(md, yt, cell, mode, NULL, k6);
        for (int i = 0; i < NS; i++)
            yn[i] = y[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i]);
        rhs_mode(md, yn, cell, mode, seen, k7);
        md->n_rhs += 6;

        /* error norm of ode45: max_i |e_i| / max(atol, rtol max(|y_i|, |yn_i|)) */
        double err = 0;
        for (int i = 0; i < NS; i++) {
            double e = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] +
                            E7 * k7[i]);
            double sc = fmax(atol, rtol * fmax(fabs(y[i]), fabs(yn[i])));
            err = fmax(err, fabs(e) / sc);
        }
        /* fmax drops a NaN, so err alone can look fine while the trial state is not:
         * check the new state and its right-hand side themselves */
        int finite = isfinite(err);
        for (int i = 0; i < NS; i++) finite = finite && isfinite(yn[i]) && isfinite(k7[i]);
        if (!finite) {
            snprintf(msg, len,
                     "integrator: the state became non-finite in a step of h = %g s from t = %.17g s "
                     "(right-hand side at the step's start: dvx/dt = %g, dvy/dt = %g m/s^2, domega/dt = %g "
                     "rad/s^2; disturbance_fx = %g N, disturbance_fy = %g N): an input or parameter drives "
                     "the model out of the floating-point range",
                     h, t, k1[3], k1[4], k1[5], md->disturbance_fx, md->disturbance_fy);
            return 1;
        }
        if (err <= 1.0) {
            double fac = err > 0 ? 0.9 * pow(err, -0.2) : 5.0;
            fac = fmin(5.0, fmax(0.2, fac));
            if (last_rejected) fac = fmin(1.0, fac);
            last_rejected = 0;
            /* frozen switches that flipped within the step: step over those whose jump does not
             * matter (their jump goes into the next right-hand side), else take the step again,
             * from its start, to just after the earliest flip that matters */
            int changed = 0, restart = event_step;
            double dk[3] = {0, 0, 0};
            if (events) {
                double est[AIRJET_N_NOZZLES], th[AIRJET_N_NOZZLES], total = 0;
                int n_changed = 0;
                Dense D;
                int dense_made = 0;
                for (int i = 0; i < AIRJET_N_NOZZLES; i++) {
                    est[i] = 0, th[i] = 2;
                    if (!nozzle_changed(mode, seen, i)) continue;
                    double da_end[3];
                    accel_jump(md, seen->w[i], airjet_thrust_mode(md, yn, cell, NULL, NULL, i), da_end);
                    for (int k = 0; k < 3; k++) dk[k] += da_end[k];
                    n_changed++;
                    /* where the earliest switch of the nozzle flipped, and the jump there and
                     * halfway to the step's end (a jump may have come and gone by then) */
                    if (!dense_made) {
                        const double *k[7] = {k1, k2, k3, k4, k5, k6, k7};
                        dense_make(&D, y, h, k);
                        dense_made = 1;
                    }
                    locate_nozzle(md, &D, yn, mode, seen, i, &th[i]);
                    if (th[i] > 1) continue; /* nothing flipped after all */
                    double ys[NS], da_flip[3], da_mid[3];
                    dense_eval(&D, th[i], ys);
                    accel_jump(md, airjet_thrust_mode(md, ys, cell, mode, NULL, i),
                               airjet_thrust_mode(md, ys, cell, NULL, NULL, i), da_flip);
                    dense_eval(&D, 0.5 * (th[i] + 1), ys);
                    accel_jump(md, airjet_thrust_mode(md, ys, cell, mode, NULL, i),
                               airjet_thrust_mode(md, ys, cell, NULL, NULL, i), da_mid);
                    est[i] = jump_measure(da_flip, da_mid, da_end, yn, (1 - th[i]) * h, rtol, atol);
                    total += est[i];
                }
                changed = n_changed > 0;
                double th_event = 2;
                if (total > EVENT_TAU) {
                    /* the flips that matter, in time order: the first is the event; the next
                     * ones plan the steps after it */
                    n_planned = 0;
                    for (int i = 0; i < AIRJET_N_NOZZLES; i++)
                        if (th[i] <= 1 && est[i] > EVENT_TAU / n_changed) {
                            int j = n_planned++;
                            for (; j > 0 && planned[j - 1] > t + th[i] * h; j--) planned[j] = planned[j - 1];
                            planned[j] = t + th[i] * h;
                            th_event = fmin(th_event, th[i]);
                        }
                }
                if (th_event <= 1 && (1 - th_event) * h > 2 * EVENT_TOL * h) {
                    /* again from t, to just after the flip, with the switches still frozen */
                    md->n_events += 1;
                    if (!event_step) h_resume = h_prop;
                    h_prop = (th_event + EVENT_TOL) * h;
                    event_step = 1;
                    continue;
                }
                if (th_event <= 1) restart = 1; /* the flip that matters is at the step's end */
            }
            md->n_accepted += 1;
            t = last ? t_end : t + h;
            memcpy(y, yn, sizeof(yn));
            /* a step shortened to land on t_end says nothing against h_prop */
            h_prop = (last && fac >= 1.0) ? fmax(h_prop, h * fac) : h * fac;
            if (event_step) { /* a step cut at an event says nothing against the step before it */
                h_prop = fmax(h_prop, h_resume);
                event_step = 0;
            }
            if (restart) { /* just after an event: start again with the switches of the state */
                rhs_mode(md, y, cell, NULL, mode, k1);
                md->n_rhs += 1;
                /* the next flip the last cut step saw: end the next step just after it */
                int next = 0;
                while (next < n_planned && planned[next] <= t + EVENT_TOL * h) next++;
                if (next < n_planned) {
                    const double dt = planned[next] - t;
                    if (dt < h_prop) {
                        h_resume = h_prop;
                        h_prop = dt * (1 + EVENT_MARGIN) + EVENT_TOL * h;
                        event_step = 1;
                    }
                    next++;
                }
                memmove(planned, planned + next, (size_t)(n_planned - next) * sizeof(planned[0]));
                n_planned -= next;
                continue;
            }
            memcpy(k1, k7, sizeof(k7)); /* first same as last */
            if (changed) /* with the jumps of the switches stepped over */
                for (int k = 0; k < 3; k++) k1[k + 3] += dk[k];
            if (events) { /* the switches of the new state decide from here on */
                ThrustPattern *tmp = mode;
                mode = seen, seen = tmp;
            }
        } else {
            md->n_rejected += 1;
            h_prop = h * fmax(0.2, 0.9 * pow(err, -0.2));
            last_rejected = 1;
        }
    }
    md->h = h_prop;
    md->time = t_end;
    return 0;
}

int airjet_advance(ModelData *md, double t_end, char *msg, size_t len) {
    int steps = 0;
    md->outputs_valid = 0;
    if (t_end - md->time <= 16 * DBL_EPSILON * fmax(fabs(md->time), 1.0)) {
        /* below the resolution of time: the state cannot change measurably */
        md->time = t_end;
        return 0;
    }
    if (md->failure_probability <= 0) return integrate_cell(md, t_end, 0, &steps, msg, len);
    while (md->time < t_end) {
        const long cell = airjet_cell_of(md->time, md->failure_period);
        double edge = (double)(cell + 1) * md->failure_period;
        if (edge >= t_end || t_end - edge <= 1e-9 * md->failure_period) edge = t_end;
        if (integrate_cell(md, edge, cell, &steps, msg, len)) return 1;
    }
    return 0;
}
