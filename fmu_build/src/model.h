/*
 * The model core of the distributed-air-jet micromanipulator: the object's state,
 * its parameters and the functions that compute eqs. (1)-(7) of the seed paper
 * (model.c, thrust.c, failures.c, dynamics.c).
 *
 * Nothing here knows about FMI.  The instance layer (instance.c, instance.h) owns the
 * calling-sequence state machine, logging, the checks of get and set calls, the step
 * and FMU states; the thin adapters fmi2_wrapper.c and fmi3_wrapper.c map one FMI
 * standard each onto that layer; this core owns the physics.  Everything is in SI
 * units.  config.h and the layout and variable tables are generated per layout by the
 * generator (fmu_build/airjet_gen, run by fmu_build/build.py and generate.py).
 */
#ifndef AIRJET_MODEL_H
#define AIRJET_MODEL_H

#include <stddef.h>
#include <stdint.h>

#include "config.h"

#define AIRJET_MAX_FACES 64
#define AIRJET_N_STATES 6
#define AIRJET_MSG_LEN 512

#if defined(AIRJET_TEST_API)
#define AIRJET_TEST_EXPORT __attribute__((visibility("default")))
#else
#define AIRJET_TEST_EXPORT
#endif

/* One nozzle of the layout: centre (m) and jet axis (0: x, 1: y). */
typedef struct {
    double x, y;
    int axis;
} Nozzle;

/* One detector of the layout: a point (m) that reads true under the object. */
typedef struct {
    double x, y;
} Detector;

extern const Nozzle AIRJET_NOZZLES[AIRJET_N_NOZZLES];
extern const Detector AIRJET_DETECTORS[AIRJET_N_DETECTORS];

/*
 * Everything that defines the instance's behaviour from now on.  Plain data
 * with no pointers, so that it can be copied, saved and serialized as bytes.
 */
typedef struct {
#ifdef AIRJET_LAYOUT_PROBE /* tests only: the same model with another struct layout (tests/test_portable_states.py) */
    char layout_probe[AIRJET_LAYOUT_PROBE];
#endif
    /* parameters (appendix A, eq. (3), object, failures, integration, locks) */
    double m, J, Cx, rho, eta, K, l, R;
    int N;
    double v_jet, c_jet, v_counter, c_counter, reach, nozzle_opening;
    double failure_probability, failure_period;
    int seed;
    double gain_dispersion;
    double x0, y0, theta0, vx0, vy0, omega0;
    int lock_x, lock_y, lock_theta;
    double rtol, atol;
    int max_steps;
    int event_location; /* 1: the integrator locates the thrust's switches (dynamics.c) */

    /* inputs */
    int valve[AIRJET_N_NOZZLES];
    double disturbance_fx, disturbance_fy;

    /* continuous state: x, y, theta, vx, vy, omega (m, m, rad, m/s, m/s, rad/s) */
    double time;
    double s[AIRJET_N_STATES];

    /* integrator memory: the next step size to try (s); part of the state so
     * that a restored run continues bit-identically */
    double h;
    double rtol_used;


    /* derived at initialization from the parameters */
    double gain[AIRJET_N_NOZZLES];
    double unit_vertex[AIRJET_MAX_FACES][2];
    double unit_normal[AIRJET_MAX_FACES][2];

    /* outputs at the current time and inputs */
    int sensor[AIRJET_N_DETECTORS];
    double F_Tx, F_Ty, M_T;
    int outputs_valid;

    /* integrator statistics since initialization */
    double n_accepted, n_rejected, n_rhs, n_events;
} ModelData;

typedef struct {
    double Fx, Fy, Mz;
} Wrench;

/*
 * The discrete part of the thrust at a state: the switches of eqs. (1)-(4) where the thrust
 * or its slope jumps.  Per nozzle (bit k: vertex k or face k of the polygon): whether the
 * object is within the nozzle's reach band at all (`active`), whether its centre is under the
 * object, which vertices lie beyond either edge of the opening's lateral span, the order of
 * each face's ends along the lateral axis, which faces are wet (their lateral extent meets the
 * opening), and for the wet faces whether P is on the main jet's side (d >= 0), within the
 * reach, and pushed (v > 0).  Recorded by airjet_thrust_mode at a state; given back to it as a
 * frozen mode, it decides those switches, so that the thrust is a smooth function of the state
 * over an integrator step.  `w`: each nozzle's thrust at the state (with the switches used).
 */
typedef struct {
    unsigned char active[AIRJET_N_NOZZLES], covered[AIRJET_N_NOZZLES];
    uint64_t below[AIRJET_N_NOZZLES], above[AIRJET_N_NOZZLES], order[AIRJET_N_NOZZLES];
    uint64_t wet[AIRJET_N_NOZZLES], main[AIRJET_N_NOZZLES], in_reach[AIRJET_N_NOZZLES], push[AIRJET_N_NOZZLES];
    Wrench w[AIRJET_N_NOZZLES];
} ThrustPattern;

enum {
    AIRJET_SWITCH_ACTIVE,  /* nozzle i: the object within its reach band */
    AIRJET_SWITCH_COVERED, /* nozzle i: its centre under the object */
    AIRJET_SWITCH_BELOW,   /* vertex n: lateral coordinate below the opening's span */
    AIRJET_SWITCH_ABOVE,   /* vertex n: above it */
    AIRJET_SWITCH_ORDER,   /* face n: its end n+1 after its end n along the lateral axis */
    AIRJET_SWITCH_MAIN,    /* wet face n: P on the main jet's side, d >= 0 */
    AIRJET_SWITCH_REACH,   /* wet face n: |d| <= reach */
    AIRJET_SWITCH_PUSH     /* wet face n, reached and facing the jet: v > 0 */
};

/* Variable table, generated from the same list as modelDescription.xml. */
typedef enum { AIRJET_REAL, AIRJET_INTEGER, AIRJET_BOOLEAN } VariableType;
typedef enum { AIRJET_PARAMETER, AIRJET_INPUT, AIRJET_OUTPUT } VariableCausality;

typedef struct {
    const char *name;
    VariableType type;
    VariableCausality causality;
    size_t offset;    /* of the value inside ModelData */
    double start;     /* default value */
    double min, max;  /* inclusive bounds; -inf / +inf where there is none */
    int positive;     /* 1: the value must be > 0 (strict bound, not expressible in the XML) */
} VariableInfo;

extern const VariableInfo AIRJET_VARIABLES[AIRJET_N_VARIABLES];

/* --- model.c: parameters, variables, initialization ------------------------ */
AIRJET_TEST_EXPORT void airjet_set_defaults(ModelData *md);
/* 0 if every parameter and input is valid, else 1 with a message naming it. */
AIRJET_TEST_EXPORT int airjet_check_values(const ModelData *md, char *msg, size_t len);
/* Derived quantities and the initial state from the parameters. */
AIRJET_TEST_EXPORT int airjet_initialize(ModelData *md, double start_time, char *msg, size_t len);
AIRJET_TEST_EXPORT void airjet_update_derived(ModelData *md);
/* The state (x, y, theta, vx, vy, omega) from the initial-state parameters. */
void airjet_set_initial_state(ModelData *md);
/* Check one value against the variable's type and bounds before storing it. */
int airjet_check_value(unsigned vr, double value, char *msg, size_t len);
double *airjet_real_ref(ModelData *md, unsigned vr);
int *airjet_int_ref(ModelData *md, unsigned vr);

/* FNV-1a checksum of serialized states. */
unsigned long long airjet_checksum(const unsigned char *p, size_t n);
/* 0 if a restored ModelData is sound (values in bounds, finite state and time), else 1 with a message. */
int airjet_check_state(const ModelData *md, char *msg, size_t len);

/* --- thrust.c: eqs. (1)-(5) and the detectors ------------------------------ */
/* Thrust force and torque on the object in state s, inputs md->valve, for
 * failure time cell `cell` (ignored when failure_probability is 0). */
AIRJET_TEST_EXPORT Wrench airjet_thrust(const ModelData *md, const double s[AIRJET_N_STATES],
                                        long cell);
/* The same with the switches of `mode` (NULL: of the state s), and, if `seen` is not NULL,
 * the switches of the state s recorded there; `only` >= 0: the thrust of nozzle `only` alone. */
Wrench airjet_thrust_mode(const ModelData *md, const double s[AIRJET_N_STATES], long cell,
                          const ThrustPattern *mode, ThrustPattern *seen, int only);
/* One switch of nozzle i (kind AIRJET_SWITCH_*, n: its vertex or face) at state s: returns its
 * value as airjet_thrust_mode decides it (0 or 1; -1: undefined there) and sets *g to a
 * continuous function of the state that is >= 0 where the value is 1 (up to round-off). */
int airjet_switch_value(const ModelData *md, const double s[AIRJET_N_STATES], int kind, int i, int n,
                        double *g);
/* 1 if the point (px, py) (m) lies inside the object's polygon in state s. */
AIRJET_TEST_EXPORT int airjet_covers(const ModelData *md, const double s[AIRJET_N_STATES],
                                     double px, double py);
void airjet_update_outputs(ModelData *md);

/* --- failures.c: counter-based random draws -------------------------------- */
/* Uniform draw in [0, 1) keyed on (seed, stream, a, b): the same key always
 * gives the same number, whatever the order of the calls. */
AIRJET_TEST_EXPORT double airjet_uniform(int seed, unsigned stream, long a, long b);
/* 1 if the elementary force of nozzle i on face n is zeroed in time cell k. */
AIRJET_TEST_EXPORT int airjet_failed(const ModelData *md, long cell, int i, int n);
/* Failure time cell of instant t (robust to round-off at the cell edges). */
AIRJET_TEST_EXPORT long airjet_cell_of(double t, double period);

/* --- dynamics.c: eqs. (6)-(7) and the integration between two instants ----- */
AIRJET_TEST_EXPORT void airjet_rhs(const ModelData *md, const double s[AIRJET_N_STATES],
                                   long cell, double ds[AIRJET_N_STATES]);
/* Advance md from md->time to t_end.  0 on success, else 1 with a message. */
AIRJET_TEST_EXPORT int airjet_advance(ModelData *md, double t_end, char *msg, size_t len);

#endif
