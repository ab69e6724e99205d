/* plate_model.h: the 3-DOF plate in C, the physics of plate3dof (src/plate3dof) with no FMI.
 *
 * The same equations as the library (docs/model.md): M qdd + B qd + K q = G (k h + b dh),
 * q = (w, phi_x, phi_y), state s = (q, qd); the exact first-order-hold step with the
 * damper-jump rule (plate3dof.stepper); every output as y = C s + Dh h + Dr dh + y0 in
 * plate3dof.outputs order (plate3dof.outputs.OutputMap). Parameter and output indices come from
 * the generated config.h (PAR_*, OUT_*), so the order cannot drift from the Python table.
 *
 * No global mutable state, no heap, no printing: a PlateModel is a plain struct the caller
 * owns; errors come back as a status and a message in a caller's buffer.
 */
#ifndef PLATE3DOF_PLATE_MODEL_H
#define PLATE3DOF_PLATE_MODEL_H

#include <stddef.h>

#include "config.h"

#define PLATE_MSG_LEN 512   /* enough for any validation message */

typedef struct {
    double p[N_PAR];        /* plate parameters, PARAMETER_NAMES order (m, Jx, ..., b4, g) */
    double xA, yA;          /* general body point A, from T */
    /* derived, by plate_model_build */
    double x[4], y[4];      /* support coordinates from T */
    double G[3][4];         /* column j = g_j = (1, -y_j, x_j) */
    double M[3][3], Minv[3][3], K[3][3], B[3][3];
    double A[6][6], Bh[6][4], Br[6][4];   /* sd = A s + Bh h + Br dh; Br = velocity jump per unit jump of h */
    double q_s[3], Q0[4];   /* static deflection, static support loads */
    double C[N_OUT][6], Dh[N_OUT][4], Dr[N_OUT][4], y0[N_OUT];   /* y = C s + Dh h + Dr dh + y0 */
    /* for the per-step plate_outputs, which evaluates the outputs from their physical meaning
     * (about 110 products instead of the map's 616, or the 270 of its nonzero entries) */
    double gA[3];           /* (1, -yA, xA): point A's row of G */
    double unload_gain[4];  /* -1/Q0_j, 0 where Q0_j = 0 (unload_j = -S_j / Q0_j) */
} PlateModel;

/* The exact step for one step size dt: s(dt) = Phi s + Gamma0 F0 + Gamma1 F1 with the
 * generalised force F(t_k + tau) = F0 + F1 tau, F0 = G (k h + b dh), F1 = G (k dh)
 * (plate3dof.stepper.Discretisation). */
typedef struct {
    double dt;
    double Phi[6][6], Gamma0[6][3], Gamma1[6][3];
} PlateDiscretisation;

/* Check the parameters against the rules of plate3dof.params.validate (same order, same
 * message text "parameter NAME = VALUE breaks the rule: RULE", values printed as Python's repr
 * of a float) and also that xA, yA are finite. Returns 0 if valid, else nonzero with msg set. */
int plate_validate(const double p[N_PAR], double xA, double yA, char *msg, size_t len);

/* Validate, then fill every derived field. Returns 0, or nonzero with msg set: 1 a rule of
 * plate_validate broken (m untouched except for p, xA, yA), 2 valid parameters whose magnitudes
 * overflow a derived matrix (or underflow K to singular) in double precision. */
int plate_model_build(PlateModel *m, const double p[N_PAR], double xA, double yA,
                      char *msg, size_t len);

/* The augmented matrix exponential for step size dt > 0 (scaling and squaring, Pade 13).
 * Returns 0, 1 if dt is not > 0 and finite (d untouched), 2 if the exponential overflowed
 * (d not usable). (Extended from void: the caller can refuse the step with a reason.) */
int plate_discretise(const PlateModel *m, double dt, PlateDiscretisation *d);
/* the largest eigenvalue of Minv X, X symmetric positive semi-definite (power iteration) */
double plate_largest_eigenvalue(const double Minv[3][3], const double X[3][3]);
/* the same for any system sd = A s + [0; Minv F] (a contact set's A): 1 if not finite;
 * *squarings (unless NULL) the exponential's squarings, its cost (la_expm) */
int plate_discretise_system(const double A[6][6], const double Minv[3][3], double dt,
                            PlateDiscretisation *d, int *squarings);

/* The state just after inputs h have been applied at the current time: qd jumps by
 * Minv G diag(b) (h - h_end), q does not. */
void plate_post_jump(const PlateModel *m, const double s[6], const double h_end[4],
                     const double h[4], double s_post[6]);

/* One co-simulation step of d->dt from state (s, h_end) with inputs h + dh (t - t_k):
 * applies the jump rule, advances s in place, sets h_end = h + dh dt. Returns 0, or 1 if the
 * new state would not be finite (overflow), leaving s and h_end untouched. (Extended from
 * void for that reason.) */
int plate_step(const PlateModel *m, const PlateDiscretisation *d, double s[6], double h_end[4],
               const double h[4], const double dh[4]);

/* Every output (OUTPUTS order) for state s (already post-jump in co-simulation) and inputs.
 * Returns 0, or 1 if an output is not finite (magnitudes beyond the double range; extended
 * from void so the caller can say so). */
int plate_outputs(const PlateModel *m, const double s[6], const double h[4], const double dh[4],
                  double y[N_OUT]);

/* True (1) if any wheel load Q_j < 0 in y. */
int plate_liftoff(const double y[N_OUT]);

/* The continuous model (model exchange): sd = A s + Bh h + Br dh. */
void plate_derivatives(const PlateModel *m, const double s[6], const double h[4],
                       const double dh[4], double sd[6]);

/* At rest in equilibrium on constant heights h: K q = G diag(k) h, qd = 0. */
void plate_equilibrium(const PlateModel *m, const double h[4], double s[6]);

/* The steady response to the ramp h + dh t at t = 0 (plate3dof.linear_system.on_ramp):
 * q = q0 + qd t with K qd = G k dh, K q0 + B qd = G (k h + b dh); s = (q0, qd). */
void plate_on_ramp(const PlateModel *m, const double h[4], const double dh[4], double s[6]);

#endif
