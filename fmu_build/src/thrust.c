/*
 * Thrust force and torque of the air jets on the object: eqs. (1)-(5) of the
 * seed paper, with the readings of fmu_build/MODEL.md.  And the detectors.
 *
 * The object is a regular N-gon of circumradius R turned by theta.  Face n
 * joins vertices n and n+1; its outward normal o_n points at angle
 * theta + pi (2n+1)/N, and the force of eq. (1) acts along u_n = -o_n.
 */
#include <math.h>
#include <stdint.h>

#include "model.h"

/* min and max of finite numbers, inlined (libm's fmin and fmax are calls: 13 % of a step's
 * instructions under callgrind) */
#define MIN(a, b) ((a) < (b) ? (a) : (b))
#define MAX(a, b) ((a) > (b) ? (a) : (b))

/* the face loop's helpers are inlined into it (a call per face costs a third of a step) */
#if defined(__GNUC__)
#define HOT_INLINE static inline __attribute__((always_inline))
#else
#define HOT_INLINE static inline
#endif

typedef struct {
    double vx[AIRJET_MAX_FACES + 1], vy[AIRJET_MAX_FACES + 1]; /* vertices, closed */
    double ox[AIRJET_MAX_FACES], oy[AIRJET_MAX_FACES];         /* outward normals */
    int n;
    double inradius;
} Polygon;

static void make_polygon(const ModelData *md, const double s[AIRJET_N_STATES], Polygon *p) {
    double c = cos(s[2]), sn = sin(s[2]);
    p->n = md->N < 3 ? 3 : md->N > AIRJET_MAX_FACES ? AIRJET_MAX_FACES : md->N;
    for (int k = 0; k < p->n; k++) {
        double ux = md->unit_vertex[k][0], uy = md->unit_vertex[k][1];
        p->vx[k] = s[0] + md->R * (c * ux - sn * uy);
        p->vy[k] = s[1] + md->R * (sn * ux + c * uy);
        double nx = md->unit_normal[k][0], ny = md->unit_normal[k][1];
        p->ox[k] = c * nx - sn * ny;
        p->oy[k] = sn * nx + c * ny;
    }
    p->vx[p->n] = p->vx[0];
    p->vy[p->n] = p->vy[0];
    p->inradius = md->R * cos(3.14159265358979323846 / p->n);
}

/* Point inside the convex polygon (boundary included). */
static int inside(const Polygon *p, double gx, double gy, double R, double px, double py) {
    double dx = px - gx, dy = py - gy, r2 = dx * dx + dy * dy;
    if (r2 > R * R) return 0;
    if (r2 <= p->inradius * p->inradius) return 1;
    for (int k = 0; k < p->n; k++)
        if ((px - p->vx[k]) * p->ox[k] + (py - p->vy[k]) * p->oy[k] > 0) return 0;
    return 1;
}

int airjet_covers(const ModelData *md, const double s[AIRJET_N_STATES], double px, double py) {
    Polygon p;
    make_polygon(md, s, &p);
    return inside(&p, s[0], s[1], md->R, px, py);
}

/* One nozzle with its valve open: centre c, jet direction j = sgn(a) e, lateral direction t. */
typedef struct {
    const Nozzle *nz;
    double ex, ey, jx, jy, tx, ty;
    int a;
} Jet;

static inline Jet jet_of(const ModelData *md, int i) {
    Jet J;
    J.nz = &AIRJET_NOZZLES[i];
    J.a = md->valve[i];
    J.ex = J.nz->axis == 0 ? 1.0 : 0.0, J.ey = 1.0 - J.ex;
    J.jx = J.a * J.ex, J.jy = J.a * J.ey;
    J.tx = -J.ey, J.ty = J.ex;
    return J;
}

/* cull: the object's circumcircle must meet the jet's reach band (lateral and along the axis) */
static inline int culled(const ModelData *md, const Jet *J, double gx, double gy, double *g) {
    const double rx = gx - J->nz->x, ry = gy - J->nz->y, half_w = 0.5 * md->nozzle_opening;
    const double lat = fabs(rx * J->tx + ry * J->ty), along = fabs(rx * J->ex + ry * J->ey);
    if (g) *g = MIN(md->R + half_w - lat, md->reach + md->R - along);
    return lat >= md->R + half_w || along > md->reach + md->R;
}

/* Lateral coordinate of vertex k relative to the nozzle's centre. */
HOT_INLINE double vertex_lateral(const Polygon *p, int k, const Jet *J) {
    return (p->vx[k] - J->nz->x) * J->tx + (p->vy[k] - J->nz->y) * J->ty;
}

/* The switches of one face decided along the way (-1 on input: decide from the state). */
typedef struct {
    int main_jet, reached, push;
    double d, v;
} FaceSwitches;

/*
 * Eqs. (1)-(3) for face n under jet J, on the wet span [lo, hi] of lateral coordinates (ta, tb:
 * the face's ends): P at the middle of the span, its distance d along j, the air speed, the
 * relative speed v and, if w is not NULL, the elementary force and its torque added to w and wi.
 * `front`: the face faces the oncoming main jet (o.j < 0), `back`: the counter-jet (o.j > 0).
 */
HOT_INLINE void face_thrust(const ModelData *md, const Polygon *p, const Jet *J, int i, int n, double ta,
                            double tb, double lo, double hi, int front, int back, const double s[AIRJET_N_STATES],
                            long cell, FaceSwitches *fs, Wrench *w, Wrench *wi) {
    /* P: middle of the wet area on the face (tb = ta: an edge-on face, no wet area) */
    const double f = (0.5 * (lo + hi) - ta) / (tb != ta ? tb - ta : 1.0);
    const double px = p->vx[n] + f * (p->vx[n + 1] - p->vx[n]);
    const double py = p->vy[n] + f * (p->vy[n + 1] - p->vy[n]);
    const double d = (px - J->nz->x) * J->jx + (py - J->nz->y) * J->jy;
    fs->d = d;
    fs->v = 0;
    if (fs->reached < 0) fs->reached = fabs(d) <= md->reach;
    if (fs->main_jet < 0) fs->main_jet = d >= 0;
    if (!fs->reached) return;
    double v_air; /* signed speed along j, eq. (3) */
    if (fs->main_jet) {
        if (!front) return; /* main jet: faces that face the oncoming flow */
        v_air = md->v_jet * md->gain[i] * exp(-d * d / md->c_jet);
    } else {
        if (!back) return; /* counter-jet blows along -j */
        v_air = -md->v_counter * md->gain[i] * exp(-d * d / md->c_counter);
    }
    /* eq. (2): relative speed along the inward normal u = -o */
    const double ux = -p->ox[n], uy = -p->oy[n];
    const double v = (v_air * J->jx - s[3]) * ux + (v_air * J->jy - s[4]) * uy;
    fs->v = v;
    if (fs->push < 0) fs->push = v > 0;
    if (!fs->push || !w) return; /* air does not pull */
    if (md->failure_probability > 0 && airjet_failed(md, cell, i, n)) return;
    const double mag = 0.5 * md->rho * md->Cx * md->l * (hi - lo) * v * v; /* eq. (1), s = (hi-lo) l */
    const double fx = mag * ux, fy = mag * uy;
    const double mz = (px - s[0]) * fy - (py - s[1]) * fx; /* eq. (5) */
    w->Fx += fx, w->Fy += fy, w->Mz += mz;
    if (wi) wi->Fx += fx, wi->Fy += fy, wi->Mz += mz;
}

/* Record face n's switches decided by the state (face wet in the state). */
HOT_INLINE void record_face(ThrustPattern *seen, int i, uint64_t bit, const FaceSwitches *fs) {
    seen->wet[i] |= bit;
    if (fs->main_jet) seen->main[i] |= bit;
    if (fs->reached) seen->in_reach[i] |= bit;
    if (fs->push > 0) seen->push[i] |= bit;
}

Wrench airjet_thrust(const ModelData *md, const double s[AIRJET_N_STATES], long cell) {
    return airjet_thrust_mode(md, s, cell, NULL, NULL, -1);
}

/* The thrust with the state's own switches (of nozzle `only` alone if only >= 0). */
static Wrench thrust_of_state(const ModelData *md, const double s[AIRJET_N_STATES], long cell, int only) {
    Wrench w = {0, 0, 0};
    Polygon p;
    int polygon_made = 0;
    const double half_w = 0.5 * md->nozzle_opening;
    const int i0 = only >= 0 ? only : 0, i1 = only >= 0 ? only + 1 : AIRJET_N_NOZZLES;
    for (int i = i0; i < i1; i++) {
        if (md->valve[i] == 0) continue;
        const Jet J = jet_of(md, i);
        if (culled(md, &J, s[0], s[1], NULL)) continue;
        if (!polygon_made) {
            make_polygon(md, s, &p);
            polygon_made = 1;
        }
        if (inside(&p, s[0], s[1], md->R, J.nz->x, J.nz->y)) continue; /* nozzle under the object */
        /* lateral coordinates of the vertices (the polygon is closed: vertex n = vertex 0) */
        double tv[AIRJET_MAX_FACES + 1];
        for (int k = 0; k <= p.n; k++) tv[k] = vertex_lateral(&p, k, &J);
        for (int n = 0; n < p.n; n++) {
            const double oj = p.ox[n] * J.jx + p.oy[n] * J.jy;
            if (oj == 0) continue; /* face parallel to the jet */
            /* lateral coordinates of the face's ends, relative to the nozzle centre, and the wet
             * span: their overlap with the opening */
            const double ta = tv[n], tb = tv[n + 1];
            const double lo = MAX(MIN(ta, tb), -half_w), hi = MIN(MAX(ta, tb), half_w);
            if (hi <= lo) continue; /* the opening's span misses the face */
            FaceSwitches fs = {-1, -1, -1, 0, 0};
            face_thrust(md, &p, &J, i, n, ta, tb, lo, hi, oj < 0, oj > 0, s, cell, &fs, &w, NULL);
        }
    }
    return w;
}

Wrench airjet_thrust_mode(const ModelData *md, const double s[AIRJET_N_STATES], long cell,
                          const ThrustPattern *mode, ThrustPattern *seen, int only) {
    if (!mode && !seen) return thrust_of_state(md, s, cell, only);
    Wrench w = {0, 0, 0};
    Polygon p;
    int polygon_made = 0;
    const double half_w = 0.5 * md->nozzle_opening;
    const double gx = s[0], gy = s[1];
    const int i0 = only >= 0 ? only : 0, i1 = only >= 0 ? only + 1 : AIRJET_N_NOZZLES;

    for (int i = i0; i < i1; i++) {
        Wrench wi = {0, 0, 0};
        if (seen) {
            seen->active[i] = seen->covered[i] = 0;
            seen->below[i] = seen->above[i] = seen->order[i] = 0;
            seen->wet[i] = seen->main[i] = seen->in_reach[i] = seen->push[i] = 0;
            seen->w[i] = wi;
        }
        if (md->valve[i] == 0) continue;
        const Jet J = jet_of(md, i);
        const int far = culled(md, &J, gx, gy, NULL);
        /* rec: where this nozzle's switches in the state are recorded along the way; where the
         * frozen mode has the nozzle out of reach or covered and the state has not (or the other
         * way round), they are recorded first by a pass with the state's own switches */
        ThrustPattern *rec = seen;
        if (rec && mode && mode->active[i] != !far) {
            airjet_thrust_mode(md, s, cell, NULL, rec, i);
            rec->w[i] = wi; /* w: the thrust with the frozen switches */
            rec = NULL;
        }
        if (rec) rec->active[i] = (unsigned char)!far;
        if (mode ? !mode->active[i] : far) continue;
        if (!polygon_made) {
            make_polygon(md, s, &p);
            polygon_made = 1;
        }
        const int covered = inside(&p, gx, gy, md->R, J.nz->x, J.nz->y);
        if (rec && mode && mode->covered[i] != covered) {
            airjet_thrust_mode(md, s, cell, NULL, rec, i);
            rec->w[i] = wi; /* w: the thrust with the frozen switches */
            rec = NULL;
        }
        /* lateral coordinates of the vertices (the polygon is closed: vertex n = vertex 0) */
        double tv[AIRJET_MAX_FACES + 1];
        for (int k = 0; k <= p.n; k++) tv[k] = vertex_lateral(&p, k, &J);
        /* which vertices lie beyond the opening's span */
        uint64_t below = 0, above = 0;
        for (int k = 0; k < p.n; k++) {
            if (tv[k] <= -half_w) below |= (uint64_t)1 << k;
            if (tv[k] >= half_w) above |= (uint64_t)1 << k;
        }
        if (rec) {
            rec->covered[i] = (unsigned char)covered;
            rec->below[i] = below, rec->above[i] = above;
        }
        if (mode ? mode->covered[i] : covered) continue; /* nozzle under the object */

        for (int n = 0; n < p.n; n++) {
            const uint64_t bit = (uint64_t)1 << n, bit1 = n + 1 == p.n ? 1 : bit << 1; /* vertices n, n+1 */
            const double oj = p.ox[n] * J.jx + p.oy[n] * J.jy;
            /* lateral coordinates of the face's ends, relative to the nozzle centre */
            const double ta = tv[n], tb = tv[n + 1];
            /* the state's wet span: overlap of the face's lateral extent with the opening */
            const double lo = MAX(MIN(ta, tb), -half_w), hi = MIN(MAX(ta, tb), half_w);
            const int wet = oj != 0 && hi > lo; /* dry: parallel to the jet or beside the opening */
            /* wet as the switches see it: not both ends beyond the same edge of the span (a face
             * along the jet, or with an end on an edge, is wet with a wet area of zero) */
            const int zwet = !((above & bit) && (above & bit1)) && !((below & bit) && (below & bit1));
            if (rec && tb > ta) rec->order[i] |= bit;
            if (!mode) {
                if (rec && zwet && !wet) {
                    FaceSwitches fs = {-1, -1, -1, 0, 0};
                    face_thrust(md, &p, &J, i, n, ta, tb, lo, hi, oj < 0, oj > 0, s, cell, &fs, NULL, NULL);
                    record_face(rec, i, bit, &fs);
                }
                if (!wet) continue;
                FaceSwitches fs = {-1, -1, -1, 0, 0};
                face_thrust(md, &p, &J, i, n, ta, tb, lo, hi, oj < 0, oj > 0, s, cell, &fs, &w, &wi);
                if (rec) record_face(rec, i, bit, &fs);
                continue;
            }
            /* frozen switches: the span's ends from the frozen order and vertex sides (continued
             * beyond them, so the wet area may shrink below zero), front or back from the order */
            if (!(mode->wet[i] & bit)) {
                if (rec && zwet) { /* a face that got wet: its switches, for the next mode */
                    FaceSwitches fs = {-1, -1, -1, 0, 0};
                    face_thrust(md, &p, &J, i, n, ta, tb, lo, hi, oj < 0, oj > 0, s, cell, &fs, NULL, NULL);
                    record_face(rec, i, bit, &fs);
                }
                continue;
            }
            const int ord = (mode->order[i] & bit) != 0; /* tb > ta */
            const uint64_t bmin = ord ? bit : bit1, bmax = ord ? bit1 : bit;
            const double lo_f = (mode->below[i] & bmin) ? -half_w : (ord ? ta : tb);
            const double hi_f = (mode->above[i] & bmax) ? half_w : (ord ? tb : ta);
            const int front = J.a > 0 ? !ord : ord; /* o.j < 0: tb - ta has the sign of o.e = a o.j */
            FaceSwitches fs = {(mode->main[i] & bit) != 0, (mode->in_reach[i] & bit) != 0,
                               (mode->push[i] & bit) != 0, 0, 0};
            face_thrust(md, &p, &J, i, n, ta, tb, lo_f, hi_f, front, !front, s, cell, &fs, &w, &wi);
            if (rec && zwet) {
                /* the state's own switches: those of the frozen evaluation where its span and
                 * decisions are the state's, else evaluated again */
                FaceSwitches st = {-1, -1, -1, 0, 0};
                const int same_side = (oj < 0) == front;
                if (lo == lo_f && hi == hi_f && same_side && (fs.d >= 0) == fs.main_jet &&
                    (fabs(fs.d) <= md->reach) == fs.reached) {
                    st.main_jet = fs.main_jet, st.reached = fs.reached;
                    st.push = fs.reached && (fs.main_jet ? front : !front) ? fs.v > 0 : -1;
                } else {
                    face_thrust(md, &p, &J, i, n, ta, tb, lo, hi, oj < 0, oj > 0, s, cell, &st, NULL, NULL);
                }
                record_face(rec, i, bit, &st);
            }
        }
        if (seen) seen->w[i] = wi;
    }
    return w;
}

int airjet_switch_value(const ModelData *md, const double s[AIRJET_N_STATES], int kind, int i, int n,
                        double *g) {
    const Jet J = jet_of(md, i);
    if (J.a == 0) return -1;
    if (kind == AIRJET_SWITCH_ACTIVE) return !culled(md, &J, s[0], s[1], g);
    Polygon p;
    make_polygon(md, s, &p);
    const double half_w = 0.5 * md->nozzle_opening;
    if (kind == AIRJET_SWITCH_COVERED) {
        double h = -INFINITY; /* the largest signed distance to a face's line: > 0 outside */
        for (int k = 0; k < p.n; k++)
            h = MAX(h, (J.nz->x - p.vx[k]) * p.ox[k] + (J.nz->y - p.vy[k]) * p.oy[k]);
        *g = -h;
        return inside(&p, s[0], s[1], md->R, J.nz->x, J.nz->y);
    }
    if (kind == AIRJET_SWITCH_BELOW || kind == AIRJET_SWITCH_ABOVE) {
        const double t = vertex_lateral(&p, n, &J);
        *g = kind == AIRJET_SWITCH_BELOW ? -half_w - t : t - half_w;
        return kind == AIRJET_SWITCH_BELOW ? t <= -half_w : t >= half_w;
    }
    const double ta = vertex_lateral(&p, n, &J), tb = vertex_lateral(&p, n + 1 == p.n ? 0 : n + 1, &J);
    if (kind == AIRJET_SWITCH_ORDER) {
        *g = tb - ta;
        return tb > ta;
    }
    const double oj = p.ox[n] * J.jx + p.oy[n] * J.jy;
    const double lo = MAX(MIN(ta, tb), -half_w), hi = MIN(MAX(ta, tb), half_w);
    if ((ta >= half_w && tb >= half_w) || (ta <= -half_w && tb <= -half_w))
        return -1; /* dry: the face's jet switches are undefined */
    FaceSwitches fs = {-1, -1, -1, 0, 0};
    face_thrust(md, &p, &J, i, n, ta, tb, lo, hi, oj < 0, oj > 0, s, 0, &fs, NULL, NULL);
    if (kind == AIRJET_SWITCH_MAIN) {
        *g = fs.d;
        return fs.main_jet;
    }
    if (kind == AIRJET_SWITCH_REACH) {
        *g = md->reach - fabs(fs.d);
        return fs.reached;
    }
    *g = fs.v; /* AIRJET_SWITCH_PUSH: defined where the jet reaches the face and hits it */
    return fs.push < 0 ? -1 : fs.push;
}

void airjet_update_outputs(ModelData *md) {
    Polygon p;
    make_polygon(md, md->s, &p);
    for (int j = 0; j < AIRJET_N_DETECTORS; j++)
        md->sensor[j] =
            inside(&p, md->s[0], md->s[1], md->R, AIRJET_DETECTORS[j].x, AIRJET_DETECTORS[j].y);
    Wrench w = airjet_thrust(md, md->s, airjet_cell_of(md->time, md->failure_period));
    md->F_Tx = w.Fx;
    md->F_Ty = w.Fy;
    md->M_T = w.Mz;
    md->outputs_valid = 1;
}
