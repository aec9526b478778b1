/**
 * bp_pose.h - pick matrix checks and conversion to and from position variables.
 *
 * A matrix is the thesis' 12 numbers nx ox ax px ny oy ay py nz oz az pz: the rows of [R | p],
 * R's columns n, o, a are the tool axes, p in mm. Position variables hold X, Y, Z in 0.001 mm and
 * Rx, Ry, Rz in 0.0001 deg with R = Rz * Ry * Rx (docs/yaskawa.md "Units and the rotation
 * convention"); the conversion is done by mpFrameToZYXeuler / mpZYXeulerToFrame, whose frame p
 * is in the same micrometres (the thesis multiplied mm by 1000 before the call).
 */
#ifndef BP_POSE_H
#define BP_POSE_H

#include "motoPlus.h"
#include "bp_config.h"

/** BP_OK, BP_E_NAN (an entry not finite) or BP_E_NOT_ORTHONORMAL (|R^T R - I| > tol, det < 0). */
int bpCheckRotation(const double m[12], double tol);

/** BP_OK or BP_E_WORKSPACE: position p (mm) inside cfg's box, bounds included. */
int bpCheckWorkspace(const double p[3], const BP_CONFIG *cfg);

/** Position of the approach point: p - approach * a (mm), i.e. backed off along the tool z. */
void bpApproachPoint(const double m[12], double approach, double out[3]);

/**
 * Matrix -> position variable. Type, user frame, tool, figure and the external axes (data[6..])
 * come from `aux`, which must be a cartesian variable (base, robot or user). `posOverride`, when
 * not NULL, replaces p (mm). Returns OK or ERROR (mp call failed, aux is a pulse variable, a
 * value does not fit). `out` is written only on OK.
 */
int bpMatrixToPVar(const double m[12], const double *posOverride, const MP_P_VAR_BUFF *aux,
                   MP_P_VAR_BUFF *out);

/** Position variable (cartesian) -> matrix (mm). Returns OK or ERROR. */
int bpPVarToMatrix(const MP_P_VAR_BUFF *p, double m[12]);

#endif
