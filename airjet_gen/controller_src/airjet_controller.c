/*
 * AirJet exported controllers: the decision of each kind, written once for every policy.
 *
 * The numbers are the tables of airjet_policy.c; the arithmetic is the Python reference's
 * (airjet_ctrl.frozen, airjet_ctrl.vector_fields, airjet_ctrl.dynamic_vf) operation for
 * operation, in the same order, so the commands agree bit for bit.  Build with
 * -ffp-contract=off (no fused multiply-add) on every target.
 */
#include "airjet_controller.h"
#include "airjet_cell.h"

#include <math.h>
#include <stddef.h>

void airjet_controller_reset(airjet_controller_state *state)
{
    if (state != NULL) {
        state->prev[0] = 0.0;
        state->prev[1] = 0.0;
        state->has_prev = 0;
    }
}

static void close_all(int8_t *valves, int32_t n)
{
    int32_t i;
    for (i = 0; i < n; ++i) {
        valves[i] = 0;
    }
}

static int step_local(const airjet_controller *c, const uint8_t *detectors, int8_t *valves)
{
    int32_t i;
    for (i = 0; i < c->n_nozzles; ++i) {
        uint8_t omega = airjet_cell_observation(&c->view[i * AIRJET_VIEW], detectors);
        valves[i] = airjet_cell_command(&c->cell_commands[i * AIRJET_LOCAL_OBSERVATIONS], omega);
    }
    return 0;
}

/* cell of one axis: floor((f - low) * scale), clipped to [0, last]; NaN in the last cell */
static int32_t tile_cell(const airjet_tiling *t, int32_t k, double f)
{
    double c = floor((f - t->low[k]) * t->scale[k]);
    if (isnan(c) || c >= (double)t->last[k]) {
        return t->last[k];
    }
    if (c <= 0.0) {
        return 0;
    }
    return (int32_t)c;
}

static int step_tabular(const airjet_controller *c, airjet_controller_state *st, const double *obs, int8_t *valves)
{
    const airjet_tiling *t = c->tiling;
    double p[2], f[4];
    int32_t k, i, s = 0;
    for (k = 0; k < t->n_pos; ++k) {
        p[k] = obs[t->pos[k]];
        f[k] = p[k];
        f[t->n_pos + k] = st->has_prev ? p[k] - st->prev[k] : 0.0;
    }
    for (k = 0; k < t->n_axes; ++k) {
        s += tile_cell(t, k, f[k]) * t->stride[k];
    }
    for (k = 0; k < t->n_pos; ++k) {
        st->prev[k] = p[k];
    }
    st->has_prev = 1;
    for (i = 0; i < c->n_nozzles; ++i) {
        int32_t a = c->agent_of_nozzle[i];
        valves[i] = a < 0 ? (int8_t)0 : c->agent_commands[(size_t)a * (size_t)c->n_states + (size_t)s];
    }
    return 0;
}

/* ---- the dynamic vector field (airjet_ctrl.dynamic_vf.DynamicVectorField.act) ---------------- */

#define DVF_MAX_LIVE 256
/* action indices of the shared coding (-1, 0, +1) and the allocation's order of preference */
#define A_MINUS 0
#define A_CLOSED 1
#define A_PLUS 2

static double clip01(double w)
{
    return w < 0.0 ? 0.0 : (w > 1.0 ? 1.0 : w);
}

/* ThrustMap.lookup of one offset: out[k][0..1] (along, across), k = 0 valve +1, k = 1 valve -1 */
static void thrust_lookup(const airjet_dvf *d, double along, double lateral, double out[2][2])
{
    double fa = (along - d->along[0]) / (d->along[1] - d->along[0]);
    double fl = (lateral - d->lateral[0]) / (d->lateral[1] - d->lateral[0]);
    int32_t k, j;
    if (!(fa >= 0.0 && fa <= (double)(d->n_along - 1) && fl >= 0.0 && fl <= (double)(d->n_lateral - 1))) {
        for (k = 0; k < 2; ++k) {
            out[k][0] = 0.0;
            out[k][1] = 0.0;
        }
        return;
    }
    {
        int32_t ia = (int32_t)floor(fa), il = (int32_t)floor(fl);
        double wa, wl;
        if (ia > d->n_along - 2) ia = d->n_along - 2;
        if (il > d->n_lateral - 2) il = d->n_lateral - 2;
        if (ia < 0) ia = 0;
        if (il < 0) il = 0;
        wa = clip01(fa - (double)ia);
        wl = clip01(fl - (double)il);
        for (k = 0; k < 2; ++k) {
            for (j = 0; j < 2; ++j) {
#define F(a, l) d->force[(((size_t)k * (size_t)d->n_along + (size_t)(a)) * (size_t)d->n_lateral + (size_t)(l)) * 2u + (size_t)j]
                out[k][j] = ((1.0 - wa) * (1.0 - wl) * F(ia, il) + wa * (1.0 - wl) * F(ia + 1, il))
                            + (1.0 - wa) * wl * F(ia, il + 1) + wa * wl * F(ia + 1, il + 1);
#undef F
            }
        }
    }
}

/* long: the dynamic vector field's step of airjet_ctrl.dynamic_vf, in its order (target, goal, the closed
 * loop's state, the thrust-map lookups, the commands), so that it reads against the Python line for line */
static int step_dynamic(const airjet_controller *c, const double *obs, int8_t *valves)
{
    const airjet_dvf *d = c->dvf;
    double target[2], goal[2], total[2];
    double choice[DVF_MAX_LIVE][3][2];
    double strength[DVF_MAX_LIVE];
    int32_t live[DVF_MAX_LIVE], cmd[DVF_MAX_LIVE];
    static const int32_t preference[3] = {A_CLOSED, A_PLUS, A_MINUS};
    static const int8_t command[3] = {-1, 0, 1};
    int32_t n = 0, i, j, q, sweep;
    if (d->n_live > DVF_MAX_LIVE) {
        return -1;
    }
    for (q = 0; q < 2; ++q) {
        double p = obs[q] * 1e-3, v = obs[3 + q] * 1e-3;
        target[q] = d->c * v;
        if (d->has_law[q]) {
            target[q] += -d->k_p[q] * (p - d->p_ref[q]) - d->k_v[q] * (v - d->v_ref[q]);
        }
        goal[q] = target[q] * d->weight[q];
    }
    /* the thrust each controllable nozzle can give, weighted; the live ones in decreasing strength */
    for (i = 0; i < d->n_live; ++i) {
        const double *e = &d->e[2 * i], *t = &d->t[2 * i];
        double r0 = obs[0] - d->xy[2 * i], r1 = obs[1] - d->xy[2 * i + 1];
        double local[2][2], w[2][2], s0, s1, s;
        int32_t k, at;
        thrust_lookup(d, r0 * e[0] + r1 * e[1], r0 * t[0] + r1 * t[1], local);
        for (k = 0; k < 2; ++k) {
            for (q = 0; q < 2; ++q) {
                w[k][q] = (local[k][0] * e[q] + local[k][1] * t[q]) * d->weight[q];
            }
        }
        s0 = sqrt(w[0][0] * w[0][0] + w[0][1] * w[0][1]);
        s1 = sqrt(w[1][0] * w[1][0] + w[1][1] * w[1][1]);
        s = s0 > s1 ? s0 : s1;
        if (!(s > 0.0)) {
            continue;
        }
        /* stable insertion by decreasing strength */
        at = n;
        while (at > 0 && strength[at - 1] < s) {
            strength[at] = strength[at - 1];
            live[at] = live[at - 1];
            for (k = 0; k < 3; ++k) {
                choice[at][k][0] = choice[at - 1][k][0];
                choice[at][k][1] = choice[at - 1][k][1];
            }
            --at;
        }
        strength[at] = s;
        live[at] = i;
        for (q = 0; q < 2; ++q) {
            choice[at][A_CLOSED][q] = 0.0;
            choice[at][A_PLUS][q] = w[0][q];
            choice[at][A_MINUS][q] = w[1][q];
        }
        ++n;
    }
    for (j = 0; j < n; ++j) {
        cmd[j] = A_CLOSED;
    }
    total[0] = 0.0;
    total[1] = 0.0;
    for (sweep = 0; sweep < d->sweeps; ++sweep) {
        int changed = 0;
        for (j = 0; j < n; ++j) {
            double rest[2], best_e = 0.0;
            int32_t p, best = 0;
            rest[0] = total[0] - choice[j][cmd[j]][0];
            rest[1] = total[1] - choice[j][cmd[j]][1];
            for (p = 0; p < 3; ++p) {
                double e0 = goal[0] - rest[0] - choice[j][preference[p]][0];
                double e1 = goal[1] - rest[1] - choice[j][preference[p]][1];
                double e2 = e0 * e0 + e1 * e1;
                /* numpy's argmin: the first minimum, or the first NaN */
                if (p == 0 || (!isnan(best_e) && (isnan(e2) || e2 < best_e))) {
                    best_e = e2;
                    best = p;
                }
            }
            best = preference[best];
            if (best != cmd[j]) {
                cmd[j] = best;
                changed = 1;
            }
            total[0] = rest[0] + choice[j][best][0];
            total[1] = rest[1] + choice[j][best][1];
        }
        if (!changed) {
            break;
        }
    }
    close_all(valves, c->n_nozzles);
    for (j = 0; j < n; ++j) {
        valves[d->nozzle[live[j]]] = command[cmd[j]];
    }
    return 0;
}

int airjet_controller_step(const airjet_controller *controller, airjet_controller_state *state,
                           const double *obs, const uint8_t *detectors, int8_t *valves)
{
    int32_t i;
    if (controller == NULL || valves == NULL) {
        return -1;
    }
    switch (controller->kind) {
    case AIRJET_CTRL_STATIC:
        for (i = 0; i < controller->n_nozzles; ++i) {
            valves[i] = controller->valves[i];
        }
        return 0;
    case AIRJET_CTRL_LOCAL:
        if (detectors != NULL) {
            return step_local(controller, detectors, valves);
        }
        break;
    case AIRJET_CTRL_TABULAR:
        if (obs != NULL && state != NULL) {
            return step_tabular(controller, state, obs, valves);
        }
        break;
    case AIRJET_CTRL_DYNAMIC:
        if (obs != NULL && step_dynamic(controller, obs, valves) == 0) {
            return 0;
        }
        break;
    default:
        break;
    }
    close_all(valves, controller->n_nozzles);
    return -1;
}
