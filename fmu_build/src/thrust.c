/*
 * Thrust force and torque of the air jets on the object: eqs. (1)-(5) of the
 * seed paper, with the readings of fmu_build/MODEL.md.  And the detectors.
 *
 * The object is a regular N-gon of circumradius R turned by theta.  Face n
 * joins vertices n and n+1; its outward normal o_n points at angle
 * theta + pi (2n+1)/N, and the force of eq. (1) acts along u_n = -o_n.
 */
#include <math.h>

#include "model.h"

/* min and max of finite numbers, inlined (libm's fmin and fmax are calls: 13 % of a step's
 * instructions under callgrind) */
#define MIN(a, b) ((a) < (b) ? (a) : (b))
#define MAX(a, b) ((a) > (b) ? (a) : (b))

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

Wrench airjet_thrust(const ModelData *md, const double s[AIRJET_N_STATES], long cell) {
    Wrench w = {0, 0, 0};
    Polygon p;
    int polygon_made = 0;
    const double half_w = 0.5 * md->nozzle_opening;
    const double k_force = 0.5 * md->rho * md->Cx * md->l; /* eq. (1) without s v^2 */
    const double gx = s[0], gy = s[1], vox = s[3], voy = s[4];
    const int with_failures = md->failure_probability > 0;

    for (int i = 0; i < AIRJET_N_NOZZLES; i++) {
        const int a = md->valve[i];
        if (a == 0) continue;
        const Nozzle *nz = &AIRJET_NOZZLES[i];
        /* e: jet axis, j = sgn(a) e: jet direction, t: lateral direction */
        const double ex = nz->axis == 0 ? 1.0 : 0.0, ey = 1.0 - ex;
        const double jx = a * ex, jy = a * ey;
        const double tx = -ey, ty = ex;
        const double rx = gx - nz->x, ry = gy - nz->y;
        /* cull: the object's circumcircle must meet the jet's reach band */
        if (fabs(rx * tx + ry * ty) >= md->R + half_w) continue;
        if (fabs(rx * ex + ry * ey) > md->reach + md->R) continue;
        if (!polygon_made) {
            make_polygon(md, s, &p);
            polygon_made = 1;
        }
        if (inside(&p, gx, gy, md->R, nz->x, nz->y)) continue; /* nozzle under the object */

        for (int n = 0; n < p.n; n++) {
            const double oj = p.ox[n] * jx + p.oy[n] * jy;
            if (oj == 0) continue; /* face parallel to the jet */
            /* lateral coordinates of the face's ends, relative to the nozzle centre */
            const double ta = (p.vx[n] - nz->x) * tx + (p.vy[n] - nz->y) * ty;
            const double tb = (p.vx[n + 1] - nz->x) * tx + (p.vy[n + 1] - nz->y) * ty;
            const double lo = MAX(MIN(ta, tb), -half_w);
            const double hi = MIN(MAX(ta, tb), half_w);
            if (hi <= lo) continue; /* the opening's span misses the face */
            /* P: middle of the wet area on the face */
            const double f = (0.5 * (lo + hi) - ta) / (tb - ta);
            const double px = p.vx[n] + f * (p.vx[n + 1] - p.vx[n]);
            const double py = p.vy[n] + f * (p.vy[n + 1] - p.vy[n]);
            const double d = (px - nz->x) * jx + (py - nz->y) * jy;
            if (fabs(d) > md->reach) continue;
            double v_air; /* signed speed along j, eq. (3) */
            if (d >= 0) {
                if (oj >= 0) continue; /* main jet: faces that face the oncoming flow */
                v_air = md->v_jet * md->gain[i] * exp(-d * d / md->c_jet);
            } else {
                if (oj <= 0) continue; /* counter-jet blows along -j */
                v_air = -md->v_counter * md->gain[i] * exp(-d * d / md->c_counter);
            }
            /* eq. (2): relative speed along the inward normal u = -o */
            const double ux = -p.ox[n], uy = -p.oy[n];
            const double v = (v_air * jx - vox) * ux + (v_air * jy - voy) * uy;
            if (v <= 0) continue; /* air does not pull */
            if (with_failures && airjet_failed(md, cell, i, n)) continue;
            const double mag = k_force * (hi - lo) * v * v; /* eq. (1), s = (hi-lo) l */
            const double fx = mag * ux, fy = mag * uy;
            w.Fx += fx;
            w.Fy += fy;
            w.Mz += (px - gx) * fy - (py - gy) * fx; /* eq. (5) */
        }
    }
    return w;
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
