/* model_data.h of the plate FMU: all per-instance data, plain old data (the FMU state copies it). */
#ifndef PLATE3DOF_MODEL_DATA_H
#define PLATE3DOF_MODEL_DATA_H

#include "plate_model.h"
#include "plate_contact.h"

/* discretisations kept per instance, keyed by the step size: a master with a few step sizes
 * (a last shorter step, a variable-step master) pays the matrix exponential a few times only */
#define N_DISCRETISATIONS 8

/* the cache counters index disc[]: a restored FMU state is checked (model_check_data) */
#define MODEL_CHECKS_DATA 1

typedef struct {
    PlateModel m;              /* built from the parameters by plate_model_build */
    double s[6];               /* state (q, qd) at the current time, before any jump of h */
    double h_end[4];           /* what h held at the end of the last step (the jump rule) */
    double Jh[N_OUT][4];       /* co-simulation d y / d h through the jump rule: C Br + Dh */
    PlateDiscretisation disc[N_DISCRETISATIONS];
    int nDisc, nextDisc;       /* valid entries; the slot the next new step size takes */
    /* lift-off (parameter unilateral, plate_contact.h): the contact state, and the contact
     * sets' matrices and exponentials (derived from the parameters, rebuilt with them) */
    ContactState contact;
    ContactSets sets;
} ModelData;

#endif
