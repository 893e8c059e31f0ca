/*
 * Parameters, variables and initialization of the plant.
 *
 * The variable table AIRJET_VARIABLES (generated from the same list as
 * modelDescription.xml) gives each value reference its storage, default and
 * bounds; this file is the only place that reads it.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model.h"

#define PI 3.14159265358979323846

static int in_range(unsigned vr) { return vr < (unsigned)AIRJET_N_VARIABLES; }

double *airjet_real_ref(ModelData *md, unsigned vr) {
    if (!in_range(vr) || AIRJET_VARIABLES[vr].type != AIRJET_REAL) return NULL;
    return (double *)((char *)md + AIRJET_VARIABLES[vr].offset);
}

int *airjet_int_ref(ModelData *md, unsigned vr) {
    if (!in_range(vr) || AIRJET_VARIABLES[vr].type == AIRJET_REAL) return NULL;
    return (int *)((char *)md + AIRJET_VARIABLES[vr].offset);
}

void airjet_set_defaults(ModelData *md) {
    memset(md, 0, sizeof(*md));
    for (unsigned vr = 0; vr < (unsigned)AIRJET_N_VARIABLES; vr++) {
        const VariableInfo *v = &AIRJET_VARIABLES[vr];
        if (v->causality == AIRJET_OUTPUT) continue;
        if (v->type == AIRJET_REAL)
            *airjet_real_ref(md, vr) = v->start;
        else
            *airjet_int_ref(md, vr) = (int)v->start;
    }
    airjet_set_initial_state(md);
    airjet_update_derived(md);
    md->tol_used = airjet_tolerance_in_use(md, 0, 0);
}

double airjet_tolerance_in_use(const ModelData *md, int tolerance_defined, double tolerance) {
    /* an importer's tolerance tightens down to the floors of the parameters' ranges at most (rtol 1e-14; 1e-15 m,
     * where the integration still converges), so an extreme one cannot stall the integration */
    if (md->numerics == AIRJET_NUMERICS_PAPER_ODE45)
        return tolerance_defined ? fmin(md->rtol, fmax(tolerance, 1e-14)) : md->rtol;
    return tolerance_defined ? fmin(md->position_tolerance, fmax(tolerance * AIRJET_TOLERANCE_LENGTH, 1e-15))
                             : md->position_tolerance;
}

int airjet_check_value(unsigned vr, double value, char *msg, size_t len) {
    if (!in_range(vr)) {
        snprintf(msg, len, "unknown value reference %u", vr);
        return 1;
    }
    const VariableInfo *v = &AIRJET_VARIABLES[vr];
    if (v->type == AIRJET_REAL && !isfinite(value)) {
        snprintf(msg, len, "%s = %g is not a finite number", v->name, value);
        return 1;
    }
    if (v->positive && !(value > 0)) {
        snprintf(msg, len, "%s = %g must be > 0", v->name, value);
        return 1;
    }
    if (v->type == AIRJET_BOOLEAN) {
        if (value != 0 && value != 1) {
            snprintf(msg, len, "%s = %g is not a Boolean (0 or 1)", v->name, value);
            return 1;
        }
        return 0;
    }
    if (value < v->min || value > v->max) {
        snprintf(msg, len, "%s = %.15g is outside [%g, %g]", v->name, value, v->min, v->max);
        return 1;
    }
    return 0;
}

int airjet_check_values(const ModelData *md, char *msg, size_t len) {
    for (unsigned vr = 0; vr < (unsigned)AIRJET_N_VARIABLES; vr++) {
        const VariableInfo *v = &AIRJET_VARIABLES[vr];
        if (v->causality == AIRJET_OUTPUT) continue;
        const char *p = (const char *)md + v->offset;
        double value = v->type == AIRJET_REAL ? *(const double *)p : (double)*(const int *)p;
        if (airjet_check_value(vr, value, msg, len)) return 1;
    }
    return 0;
}

/* A standard normal draw from two uniform ones (Box-Muller). */
static double normal_draw(int seed, long i) {
    double u1 = airjet_uniform(seed, 2u, i, 0);
    double u2 = airjet_uniform(seed, 2u, i, 1);
    return sqrt(-2.0 * log(1.0 - u1)) * cos(2.0 * PI * u2);
}

void airjet_update_derived(ModelData *md) {
    int n_faces = md->N;
    if (n_faces < 3) n_faces = 3;
    if (n_faces > AIRJET_MAX_FACES) n_faces = AIRJET_MAX_FACES;
    for (int k = 0; k < n_faces; k++) {
        double a = 2.0 * PI * k / n_faces;
        double b = PI * (2 * k + 1) / n_faces; /* outward normal of face k */
        md->unit_vertex[k][0] = cos(a);
        md->unit_vertex[k][1] = sin(a);
        md->unit_normal[k][0] = cos(b);
        md->unit_normal[k][1] = sin(b);
    }
    for (int i = 0; i < AIRJET_N_NOZZLES; i++) {
        double g = 1.0;
        if (md->gain_dispersion > 0) g += md->gain_dispersion * normal_draw(md->seed, i);
        md->gain[i] = g > 0 ? g : 0; /* a nozzle cannot blow backwards */
    }
    md->outputs_valid = 0;
}

void airjet_set_initial_state(ModelData *md) {
    md->s[0] = md->x0;
    md->s[1] = md->y0;
    md->s[2] = md->theta0;
    md->s[3] = md->lock_x ? 0.0 : md->vx0; /* a locked degree of freedom does not move */
    md->s[4] = md->lock_y ? 0.0 : md->vy0;
    md->s[5] = md->lock_theta ? 0.0 : md->omega0;
    md->outputs_valid = 0;
}

int airjet_initialize(ModelData *md, double start_time, char *msg, size_t len) {
    if (airjet_check_values(md, msg, len)) return 1;
    md->time = start_time;
    airjet_set_initial_state(md);
    md->h = 0;
    md->tol_used = airjet_tolerance_in_use(md, 0, 0); /* the FMI layer tightens it with the experiment's */
    md->n_accepted = md->n_rejected = md->n_rhs = md->n_events = 0;
    airjet_update_derived(md);
    return 0;
}

unsigned long long airjet_checksum(const unsigned char *p, size_t n) {
    unsigned long long h = 0xcbf29ce484222325ULL; /* FNV-1a, 64 bits */
    for (size_t i = 0; i < n; i++) {
        h ^= p[i];
        h *= 0x100000001b3ULL;
    }
    return h;
}

int airjet_check_state(const ModelData *md, char *msg, size_t len) {
    if (airjet_check_values(md, msg, len)) return 1;
    if (!isfinite(md->time) || !isfinite(md->h) || md->h < 0 || !(md->tol_used > 0 && md->tol_used < 1)) {
        snprintf(msg, len, "invalid time, step size or tolerance");
        return 1;
    }
    for (int i = 0; i < AIRJET_N_STATES; i++) {
        if (!isfinite(md->s[i])) {
            snprintf(msg, len, "state component %d is not finite", i);
            return 1;
        }
    }
    return 0;
}
