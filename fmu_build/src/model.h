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
 * generator (airjet_gen, run by fmu_build/build.py and generate.py).
 */
#ifndef AIRJET_MODEL_H
#define AIRJET_MODEL_H

#include <stddef.h>
#include <stdint.h>

#include "config.h"

#define AIRJET_MAX_FACES 64
/* the parameter numerics: the FMU's own integration (dynamics.c), or the paper's ode45 */
#define AIRJET_NUMERICS_SWITCH_LOCATED 0
#define AIRJET_NUMERICS_PAPER_ODE45 1
/* an importer's tolerance t (relative, FMI) tightens position_tolerance to t times this length (m) */
#define AIRJET_TOLERANCE_LENGTH 1e-3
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
    int numerics; /* AIRJET_NUMERICS_*: how eq. (7) is integrated between communication points (dynamics.c) */
    double position_tolerance; /* switch-located: the local error bound of one step (m) */
    double rtol, atol;         /* paper-ode45: ode45's tolerances */
    int max_steps;

    /* inputs */
    int valve[AIRJET_N_NOZZLES];
    double disturbance_fx, disturbance_fy;

    /* continuous state: x, y, theta, vx, vy, omega (m, m, rad, m/s, m/s, rad/s) */
    double time;
    double s[AIRJET_N_STATES];

    /* integrator memory: the next step size to try (s); part of the state so
     * that a restored run continues bit-identically */
    double h;
    /* the tolerance in use: position_tolerance (m) or rtol, each tightened by the importer's
     * tolerance when that is smaller (airjet_tolerance_in_use) */
    double tol_used;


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
 *
 * Recorded at a state under a frozen mode, `cmain`, `creach` and `cpush` hold, for the faces wet
 * in the mode, the same three switches of the mode's smooth continuation (P on the frozen wet
 * span): a face that flips to the counter-jet's side and then leaves the opening within one step
 * is dry at the step's end, where its own switches are undefined, but its continuation says it
 * flipped (dynamics.c compares the mode with these).
 */
typedef struct {
    unsigned char active[AIRJET_N_NOZZLES], covered[AIRJET_N_NOZZLES];
    uint64_t below[AIRJET_N_NOZZLES], above[AIRJET_N_NOZZLES], order[AIRJET_N_NOZZLES];
    uint64_t wet[AIRJET_N_NOZZLES], main[AIRJET_N_NOZZLES], in_reach[AIRJET_N_NOZZLES], push[AIRJET_N_NOZZLES];
    uint64_t cmain[AIRJET_N_NOZZLES], creach[AIRJET_N_NOZZLES], cpush[AIRJET_N_NOZZLES];
    uint64_t acts[AIRJET_N_NOZZLES]; /* the faces that push the object (reached, on their side, v > 0, not failed) */
    short acting[AIRJET_N_NOZZLES];  /* the nozzles with a face that acts, ascending ... */
    int n_acting;                    /* ... and their number */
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
/* The integrator's tolerance for the numerics of md, with an importer's tolerance (FMI's
 * fmi2SetupExperiment, FMI 3.0's fmi3EnterInitializationMode) when it is defined: it can only tighten. */
AIRJET_TEST_EXPORT double airjet_tolerance_in_use(const ModelData *md, int tolerance_defined, double tolerance);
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
/* The same with every switch frozen in `mode`, visiting only what the mode lets act (the integrator's
 * stages); equal bit for bit to airjet_thrust_mode(md, s, cell, mode, NULL, -1).  With `cont`, the
 * switches of the mode's continuation at s and each nozzle's frozen thrust are recorded there. */
AIRJET_TEST_EXPORT Wrench airjet_thrust_frozen(const ModelData *md, const double s[AIRJET_N_STATES], long cell,
                                               const ThrustPattern *mode, ThrustPattern *cont);
/* The thrust of nozzle i alone at s with the state's switches less that with the switches of `mode`. */
Wrench airjet_nozzle_jump(const ModelData *md, const double s[AIRJET_N_STATES], long cell, const ThrustPattern *mode,
                          int i);
/* One switch of nozzle i (kind AIRJET_SWITCH_*, n: its vertex or face) at state s: returns its
 * value as airjet_thrust_mode decides it (0 or 1; -1: undefined there) and sets *g to a
 * continuous function of the state that is >= 0 where the value is 1 (up to round-off).  With a
 * mode, a face's MAIN, REACH and PUSH are those of the mode's continuation (P on the frozen span). */
int airjet_switch_value(const ModelData *md, const double s[AIRJET_N_STATES], const ThrustPattern *mode, int kind,
                        int i, int n, double *g);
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
