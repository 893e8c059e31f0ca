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

/* Of the polygon at state s, only face n's two vertices (n and n + 1, closed) and its normal: what one
 * face's switches need (airjet_switch_value), at a fraction of make_polygon's cost. */
static void make_face(const ModelData *md, const double s[AIRJET_N_STATES], Polygon *p, int n) {
    double c = cos(s[2]), sn = sin(s[2]);
    p->n = md->N < 3 ? 3 : md->N > AIRJET_MAX_FACES ? AIRJET_MAX_FACES : md->N;
    for (int j = 0; j < 2; j++) {
        const int k = n + j == p->n ? 0 : n + j;
        double ux = md->unit_vertex[k][0], uy = md->unit_vertex[k][1];
        p->vx[n + j] = s[0] + md->R * (c * ux - sn * uy);
        p->vy[n + j] = s[1] + md->R * (sn * ux + c * uy);
    }
    double nx = md->unit_normal[n][0], ny = md->unit_normal[n][1];
    p->ox[n] = c * nx - sn * ny;
    p->oy[n] = sn * nx + c * ny;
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
 * relative speed v and, if w is not NULL, the elementary force and its torque added to w and wi
 * (returns 1 then).  `front`: the face faces the oncoming main jet (o.j < 0), `back`: the
 * counter-jet (o.j > 0).  `cell` < 0: the caller knows the force has not failed.
 */
HOT_INLINE int face_thrust(const ModelData *md, const Polygon *p, const Jet *J, int i, int n, double ta,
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
    if (!fs->reached) return 0;
    double v_air; /* signed speed along j, eq. (3) */
    if (fs->main_jet) {
        if (!front) return 0; /* main jet: faces that face the oncoming flow */
        v_air = md->v_jet * md->gain[i] * exp(-d * d / md->c_jet);
    } else {
        if (!back) return 0; /* counter-jet blows along -j */
        v_air = -md->v_counter * md->gain[i] * exp(-d * d / md->c_counter);
    }
    /* eq. (2): relative speed along the inward normal u = -o */
    const double ux = -p->ox[n], uy = -p->oy[n];
    const double v = (v_air * J->jx - s[3]) * ux + (v_air * J->jy - s[4]) * uy;
    fs->v = v;
    if (fs->push < 0) fs->push = v > 0;
    if (!fs->push || !w) return 0; /* air does not pull */
    if (cell >= 0 && md->failure_probability > 0 && airjet_failed(md, cell, i, n)) return 0;
    const double mag = 0.5 * md->rho * md->Cx * md->l * (hi - lo) * v * v; /* eq. (1), s = (hi-lo) l */
    const double fx = mag * ux, fy = mag * uy;
    const double mz = (px - s[0]) * fy - (py - s[1]) * fx; /* eq. (5) */
    w->Fx += fx, w->Fy += fy, w->Mz += mz;
    if (wi) wi->Fx += fx, wi->Fy += fy, wi->Mz += mz;
    return 1;
}

/* Face n of nozzle i as `mode` froze it: its wet span [lo, hi] from the frozen order and vertex sides
 * (continued beyond them, so the wet area may shrink below zero), whether it faces the main jet, and
 * its frozen jet switches in fs.  ta, tb: the lateral coordinates of its ends now. */
HOT_INLINE void frozen_face(const ThrustPattern *mode, const Jet *J, int i, int n, int n_faces, double ta,
                            double tb, double half_w, double *lo, double *hi, int *front, FaceSwitches *fs) {
    const uint64_t bit = (uint64_t)1 << n, bit1 = n + 1 == n_faces ? 1 : bit << 1; /* vertices n, n+1 */
    const int ord = (mode->order[i] & bit) != 0; /* tb > ta */
    const uint64_t bmin = ord ? bit : bit1, bmax = ord ? bit1 : bit;
    *lo = (mode->below[i] & bmin) ? -half_w : (ord ? ta : tb);
    *hi = (mode->above[i] & bmax) ? half_w : (ord ? tb : ta);
    *front = J->a > 0 ? !ord : ord; /* o.j < 0: tb - ta has the sign of o.e = a o.j */
    fs->main_jet = (mode->main[i] & bit) != 0, fs->reached = (mode->in_reach[i] & bit) != 0;
    fs->push = (mode->push[i] & bit) != 0;
    fs->d = fs->v = 0;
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
/* The polygon at a state, made once for the evaluations that share that state. */
typedef struct {
    Polygon p;
    int made;
} Shape;

static Wrench thrust_of_state(const ModelData *md, const double s[AIRJET_N_STATES], long cell, int only, Shape *sh) {
    Wrench w = {0, 0, 0};
    Polygon *const pp = &sh->p;
    const double half_w = 0.5 * md->nozzle_opening;
    const int i0 = only >= 0 ? only : 0, i1 = only >= 0 ? only + 1 : AIRJET_N_NOZZLES;
    for (int i = i0; i < i1; i++) {
        if (md->valve[i] == 0) continue;
        const Jet J = jet_of(md, i);
        if (culled(md, &J, s[0], s[1], NULL)) continue;
        if (!sh->made) {
            make_polygon(md, s, pp);
            sh->made = 1;
        }
        if (inside(pp, s[0], s[1], md->R, J.nz->x, J.nz->y)) continue; /* nozzle under the object */
        /* lateral coordinates of the vertices (the polygon is closed: vertex n = vertex 0) */
        double tv[AIRJET_MAX_FACES + 1];
        for (int k = 0; k <= pp->n; k++) tv[k] = vertex_lateral(pp, k, &J);
        for (int n = 0; n < pp->n; n++) {
            const double oj = pp->ox[n] * J.jx + pp->oy[n] * J.jy;
            if (oj == 0) continue; /* face parallel to the jet */
            /* lateral coordinates of the face's ends, relative to the nozzle centre, and the wet
             * span: their overlap with the opening */
            const double ta = tv[n], tb = tv[n + 1];
            const double lo = MAX(MIN(ta, tb), -half_w), hi = MIN(MAX(ta, tb), half_w);
            if (hi <= lo) continue; /* the opening's span misses the face */
            FaceSwitches fs = {-1, -1, -1, 0, 0};
            face_thrust(md, pp, &J, i, n, ta, tb, lo, hi, oj < 0, oj > 0, s, cell, &fs, &w, NULL);
        }
    }
    return w;
}

/* long: one pass over the nozzles and each nozzle's faces, with the switches frozen (mode), recorded (seen)
 * or neither; the steps of a nozzle share a dozen of its locals (the opening's span, the polygon's lateral
 * coordinates, the face flags), and the hot loop stays one function */
static Wrench thrust_mode(const ModelData *md, const double s[AIRJET_N_STATES], long cell,
                          const ThrustPattern *mode, ThrustPattern *seen, int only, Shape *sh) {
    if (!mode && !seen) return thrust_of_state(md, s, cell, only, sh);
    Wrench w = {0, 0, 0};
    Polygon *const pp = &sh->p;
    const double half_w = 0.5 * md->nozzle_opening;
    const double gx = s[0], gy = s[1];
    const int i0 = only >= 0 ? only : 0, i1 = only >= 0 ? only + 1 : AIRJET_N_NOZZLES;

    for (int i = i0; i < i1; i++) {
        Wrench wi = {0, 0, 0};
        if (seen) {
            seen->active[i] = seen->covered[i] = 0;
            seen->below[i] = seen->above[i] = seen->order[i] = 0;
            seen->wet[i] = seen->main[i] = seen->in_reach[i] = seen->push[i] = 0;
            seen->cmain[i] = seen->creach[i] = seen->cpush[i] = seen->acts[i] = 0;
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
            thrust_mode(md, s, cell, NULL, rec, i, sh);
            rec->w[i] = wi; /* w: the thrust with the frozen switches */
            rec = NULL;
        }
        if (rec) rec->active[i] = (unsigned char)!far;
        if (mode ? !mode->active[i] : far) continue;
        if (!sh->made) {
            make_polygon(md, s, pp);
            sh->made = 1;
        }
        const int covered = inside(pp, gx, gy, md->R, J.nz->x, J.nz->y);
        if (rec && mode && mode->covered[i] != covered) {
            thrust_mode(md, s, cell, NULL, rec, i, sh);
            rec->w[i] = wi; /* w: the thrust with the frozen switches */
            rec = NULL;
        }
        /* lateral coordinates of the vertices (the polygon is closed: vertex n = vertex 0) */
        double tv[AIRJET_MAX_FACES + 1];
        for (int k = 0; k <= pp->n; k++) tv[k] = vertex_lateral(pp, k, &J);
        /* which vertices lie beyond the opening's span */
        uint64_t below = 0, above = 0;
        for (int k = 0; k < pp->n; k++) {
            if (tv[k] <= -half_w) below |= (uint64_t)1 << k;
            if (tv[k] >= half_w) above |= (uint64_t)1 << k;
        }
        if (rec) {
            rec->covered[i] = (unsigned char)covered;
            rec->below[i] = below, rec->above[i] = above;
        }
        if (mode ? mode->covered[i] : covered) continue; /* nozzle under the object */

        for (int n = 0; n < pp->n; n++) {
            const uint64_t bit = (uint64_t)1 << n, bit1 = n + 1 == pp->n ? 1 : bit << 1; /* vertices n, n+1 */
            const double oj = pp->ox[n] * J.jx + pp->oy[n] * J.jy;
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
                    face_thrust(md, pp, &J, i, n, ta, tb, lo, hi, oj < 0, oj > 0, s, cell, &fs, NULL, NULL);
                    record_face(rec, i, bit, &fs);
                }
                if (!wet) continue;
                FaceSwitches fs = {-1, -1, -1, 0, 0};
                const int acts = face_thrust(md, pp, &J, i, n, ta, tb, lo, hi, oj < 0, oj > 0, s, cell, &fs, &w, &wi);
                if (rec) {
                    record_face(rec, i, bit, &fs);
                    if (acts) rec->acts[i] |= bit;
                }
                continue;
            }
            /* frozen switches: the span's ends from the frozen order and vertex sides (continued
             * beyond them, so the wet area may shrink below zero), front or back from the order */
            if (!(mode->wet[i] & bit)) {
                if (rec && zwet) { /* a face that got wet: its switches, for the next mode */
                    FaceSwitches fs = {-1, -1, -1, 0, 0};
                    face_thrust(md, pp, &J, i, n, ta, tb, lo, hi, oj < 0, oj > 0, s, cell, &fs, NULL, NULL);
                    record_face(rec, i, bit, &fs);
                }
                continue;
            }
            double lo_f, hi_f;
            int front;
            FaceSwitches fs;
            frozen_face(mode, &J, i, n, pp->n, ta, tb, half_w, &lo_f, &hi_f, &front, &fs);
            face_thrust(md, pp, &J, i, n, ta, tb, lo_f, hi_f, front, !front, s, cell, &fs, &w, &wi);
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
                    face_thrust(md, pp, &J, i, n, ta, tb, lo, hi, oj < 0, oj > 0, s, cell, &st, NULL, NULL);
                }
                record_face(rec, i, bit, &st);
            }
        }
        if (seen) seen->w[i] = wi;
    }
    if (seen && !mode && only < 0) { /* the nozzles that act, for airjet_thrust_frozen */
        seen->n_acting = 0;
        for (int i = 0; i < AIRJET_N_NOZZLES; i++)
            if (seen->acts[i]) seen->acting[seen->n_acting++] = (short)i;
    }
    return w;
}

Wrench airjet_thrust_mode(const ModelData *md, const double s[AIRJET_N_STATES], long cell,
                          const ThrustPattern *mode, ThrustPattern *seen, int only) {
    Shape sh;
    sh.made = 0;
    return thrust_mode(md, s, cell, mode, seen, only, &sh);
}

/*
 * The thrust with every switch frozen in `mode` (a pattern of the state's own switches recorded at the
 * step's start): the integrator's stages inside one step.  Without `cont` it visits only the faces that
 * act in the mode (its nozzles within reach and uncovered, their wet faces reached by the jet on their
 * side, pushed and not failed), in the order of airjet_thrust_mode, and so gives its numbers bit for bit
 * at a fraction of its cost.  With `cont` it also records there, for every open nozzle, the switches of
 * the mode's continuation at s (the state's own where they are defined by the position alone: reach
 * band, covered, vertex sides, face order; on the frozen wet span: main jet, reach, push) and each
 * nozzle's frozen thrust in cont->w: what the integrator compares with the mode at a step's end.
 */
Wrench airjet_thrust_frozen(const ModelData *md, const double s[AIRJET_N_STATES], long cell,
                            const ThrustPattern *mode, ThrustPattern *cont) {
    (void)cell; /* the failures are in the mode's acts */
    Wrench w = {0, 0, 0};
    Polygon p;
    const double half_w = 0.5 * md->nozzle_opening;
    const int n_visit = cont ? AIRJET_N_NOZZLES : mode->n_acting;
    int polygon_made = 0;
    for (int j = 0; j < n_visit; j++) {
        const int i = cont ? j : mode->acting[j];
        Wrench wi = {0, 0, 0};
        if (cont) {
            cont->active[i] = cont->covered[i] = 0;
            cont->below[i] = cont->above[i] = cont->order[i] = 0;
            cont->cmain[i] = cont->creach[i] = cont->cpush[i] = 0;
            cont->w[i] = wi;
        }
        if (md->valve[i] == 0) continue;
        const Jet J = jet_of(md, i);
        if (cont) {
            cont->active[i] = (unsigned char)!culled(md, &J, s[0], s[1], NULL);
            if (!mode->active[i]) continue;
        }
        if (!polygon_made) {
            make_polygon(md, s, &p);
            polygon_made = 1;
        }
        if (cont) {
            cont->covered[i] = (unsigned char)inside(&p, s[0], s[1], md->R, J.nz->x, J.nz->y);
            if (mode->covered[i]) continue;
            for (int k = 0; k < p.n; k++) {
                const double t = vertex_lateral(&p, k, &J), t1 = vertex_lateral(&p, k + 1, &J);
                if (t <= -half_w) cont->below[i] |= (uint64_t)1 << k;
                if (t >= half_w) cont->above[i] |= (uint64_t)1 << k;
                if (t1 > t) cont->order[i] |= (uint64_t)1 << k;
            }
        }
        const uint64_t faces = cont ? mode->wet[i] : mode->acts[i];
        for (int n = 0; n < p.n && faces >> n; n++) {
            if (!(faces >> n & 1)) continue;
            const uint64_t bit = (uint64_t)1 << n;
            const double ta = vertex_lateral(&p, n, &J), tb = vertex_lateral(&p, n + 1, &J);
            double lo, hi;
            int front;
            FaceSwitches fs;
            frozen_face(mode, &J, i, n, p.n, ta, tb, half_w, &lo, &hi, &front, &fs);
            face_thrust(md, &p, &J, i, n, ta, tb, lo, hi, front, !front, s, -1, &fs,
                        (mode->acts[i] & bit) ? &w : NULL, &wi);
            if (cont) {
                if (fs.d >= 0) cont->cmain[i] |= bit;
                if (fabs(fs.d) <= md->reach) cont->creach[i] |= bit;
                if (fs.v > 0) cont->cpush[i] |= bit;
            }
        }
        if (cont) cont->w[i] = wi;
    }
    return w;
}

Wrench airjet_nozzle_jump(const ModelData *md, const double s[AIRJET_N_STATES], long cell, const ThrustPattern *mode,
                          int i) {
    Shape sh;
    sh.made = 0;
    const Wrench frozen = thrust_mode(md, s, cell, mode, NULL, i, &sh), state = thrust_mode(md, s, cell, NULL, NULL, i, &sh);
    Wrench d = {state.Fx - frozen.Fx, state.Fy - frozen.Fy, state.Mz - frozen.Mz};
    return d;
}

int airjet_switch_value(const ModelData *md, const double s[AIRJET_N_STATES], const ThrustPattern *mode, int kind,
                        int i, int n, double *g) {
    const Jet J = jet_of(md, i);
    if (J.a == 0) return -1;
    if (kind == AIRJET_SWITCH_ACTIVE) return !culled(md, &J, s[0], s[1], g);
    Polygon p;
    const double half_w = 0.5 * md->nozzle_opening;
    if (kind == AIRJET_SWITCH_COVERED) {
        make_polygon(md, s, &p);
        double h = -INFINITY; /* the largest signed distance to a face's line: > 0 outside */
        for (int k = 0; k < p.n; k++)
            h = MAX(h, (J.nz->x - p.vx[k]) * p.ox[k] + (J.nz->y - p.vy[k]) * p.oy[k]);
        *g = -h;
        return inside(&p, s[0], s[1], md->R, J.nz->x, J.nz->y);
    }
    const int nf = md->N < 3 ? 3 : md->N > AIRJET_MAX_FACES ? AIRJET_MAX_FACES : md->N;
    make_face(md, s, &p, n < nf ? n : 0); /* vertex n (and n + 1), face n */
    if (kind == AIRJET_SWITCH_BELOW || kind == AIRJET_SWITCH_ABOVE) {
        const double t = vertex_lateral(&p, n, &J);
        *g = kind == AIRJET_SWITCH_BELOW ? -half_w - t : t - half_w;
        return kind == AIRJET_SWITCH_BELOW ? t <= -half_w : t >= half_w;
    }
    const double ta = vertex_lateral(&p, n, &J), tb = vertex_lateral(&p, n + 1, &J);
    if (kind == AIRJET_SWITCH_ORDER) {
        *g = tb - ta;
        return tb > ta;
    }
    FaceSwitches fs = {-1, -1, -1, 0, 0};
    if (mode && (mode->wet[i] >> n & 1)) {
        /* the continuation: the span, the side and the other switches as the mode froze them */
        double lo_f, hi_f;
        int front;
        frozen_face(mode, &J, i, n, p.n, ta, tb, half_w, &lo_f, &hi_f, &front, &fs);
        face_thrust(md, &p, &J, i, n, ta, tb, lo_f, hi_f, front, !front, s, 0, &fs, NULL, NULL);
        if (kind == AIRJET_SWITCH_MAIN) {
            *g = fs.d;
            return fs.d >= 0;
        }
        if (kind == AIRJET_SWITCH_REACH) {
            *g = md->reach - fabs(fs.d);
            return fabs(fs.d) <= md->reach;
        }
        *g = fs.v;
        return fs.v > 0;
    }
    const double oj = p.ox[n] * J.jx + p.oy[n] * J.jy;
    const double lo = MAX(MIN(ta, tb), -half_w), hi = MIN(MAX(ta, tb), half_w);
    if ((ta >= half_w && tb >= half_w) || (ta <= -half_w && tb <= -half_w))
        return -1; /* dry: the face's jet switches are undefined */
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
