/*
 * rg_controller.h -- the closed loops of one ring, shared by both steppers (docs/model.md section 11).
 *
 * Every control interval (an integer number of drive cycles) a stepper hands the controller the mean
 * complex envelopes a, b of A and B over the interval (A = Re(a e^{i phi})), accumulated in the
 * controller's acc_* fields; rg_ctrl_update then runs the drive mode and the sense mode for the next
 * interval (zero-order hold). Modes are strategies: each drive mode (rg_drive_mode) and each sense mode
 * (rg_sense_mode) is one set of functions in rg_controller.c, chosen by one switch per family.
 */
#ifndef RG_CONTROLLER_H
#define RG_CONTROLLER_H

#include <stdint.h>

#include "rg_fields.h"

/* one control update from the interval's accumulators, ending at t_end [s] */
void rg_ctrl_update(rg_ctrl *c, double t_end, uint64_t *rng_state);

/* the loops' present outputs (drive V_ac, forcer phasor) written into a working electrode table */
void rg_ctrl_apply(const rg_ctrl *c, rg_electrode *el, int ne);

/* the exactly propagated forcing of the carrier for the present outputs: the drive's blocks scaled by
 * the complex *drive_re + i *drive_im (its phasor turned: the blocks' columns mixed), plus the unit
 * forcer blocks scaled by (*forcer_re, *forcer_im) */
void rg_ctrl_forcing(const rg_ctrl *c, double *drive_re, double *drive_im, double *forcer_re, double *forcer_im);

/* what the envelope's affine fast path (rg_affine.c) linearises its slope in for a controller */
#define RG_CTRL_NU 4
typedef struct {
    /* the controls (B_u's columns) as indices into rg_ctrl as an array of doubles, -1 for one the mode
     * does not have: the drive's phasor (V_ac and none where the drive mode runs the drive electrodes at
     * their own phases; the complex u_A of a sense mode that runs them itself, turning with the
     * pattern), then the forcer phasor */
    int field[RG_CTRL_NU];
    /* how many of the leading controls the voltage rules (a new anchor, L again) measure: the drive
     * phasor's 2, or all 4 where the mode shares the pattern's force between the drive electrodes and
     * the forcers (neither phasor alone has a scale: each passes through 0 as the pattern turns) */
    int measured;
    /* the anchor's and the linearisation's regions (state and voltages) over their defaults */
    double region;
    /* the amplitude limits the loops' update clamps the drive phasor and the forcer phasor to [V] (a span,
     * which does not clamp, must not end past them) */
    double limit[2];
} rg_ctrl_linear;
void rg_ctrl_controls(const rg_ctrl *c, rg_ctrl_linear *lc);

/* 1 if the controller is usable by a stepper (carrier: 1 for the carrier, 0 for the envelope) */
int rg_ctrl_ok(const rg_ctrl *c, int carrier);

/* a sample row's loop fields: the means of the controller's outputs since the last row (their integrals
 * then restart), lock and saturation, and before_stop */
void rg_ctrl_row(rg_ctrl *c, rg_row *row, double before_stop);

/* 1 if the drive loop runs (a drive mode other than open loop: the drive frequency moves) */
static inline int rg_ctrl_drive_active(const rg_ctrl *c)
{
    return c->drive_mode != RG_DRIVE_open_loop;
}

/* 1 if any loop runs (a mode other than open loop) */
static inline int rg_ctrl_active(const rg_ctrl *c)
{
    return rg_ctrl_drive_active(c) || c->sense_mode != RG_SENSE_open_loop;
}

#endif
