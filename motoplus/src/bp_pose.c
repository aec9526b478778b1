/** bp_pose.c - see bp_pose.h. */
#include <math.h>
#include "bp_pose.h"
#include "bp_parser.h"

static int bpFinite(double v)
{
    return v > -1e300 && v < 1e300; /* false for NaN and +-inf */
}

int bpCheckRotation(const double m[12], double tol)
{
    /* columns of R: n = (m0, m4, m8), o = (m1, m5, m9), a = (m2, m6, m10) */
    double c[3][3];
    double det;
    int i, j, k;
    for (k = 0; k < 12; ++k) {
        if (!bpFinite(m[k]))
            return BP_E_NAN;
    }
    for (j = 0; j < 3; ++j) {
        for (i = 0; i < 3; ++i)
            c[j][i] = m[4 * i + j];
    }
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) {
            double dot = c[i][0] * c[j][0] + c[i][1] * c[j][1] + c[i][2] * c[j][2];
            double want = (i == j) ? 1.0 : 0.0;
            if (!(fabs(dot - want) <= tol))
                return BP_E_NOT_ORTHONORMAL;
        }
    }
    /* det = n . (o x a): a reflection is orthonormal too but no robot pose */
    det = c[0][0] * (c[1][1] * c[2][2] - c[1][2] * c[2][1]) -
          c[0][1] * (c[1][0] * c[2][2] - c[1][2] * c[2][0]) +
          c[0][2] * (c[1][0] * c[2][1] - c[1][1] * c[2][0]);
    if (!(det > 0.0))
        return BP_E_NOT_ORTHONORMAL;
    return BP_OK;
}

int bpCheckWorkspace(const double p[3], const BP_CONFIG *cfg)
{
    int k;
    for (k = 0; k < 3; ++k) {
        if (!(p[k] >= cfg->boxMin[k] && p[k] <= cfg->boxMax[k]))
            return BP_E_WORKSPACE;
    }
    return BP_OK;
}

void bpApproachPoint(const double m[12], double approach, double out[3])
{
    out[0] = m[3] - approach * m[2];
    out[1] = m[7] - approach * m[6];
    out[2] = m[11] - approach * m[10];
}

int bpMatrixToPVar(const double m[12], const double *posOverride, const MP_P_VAR_BUFF *aux,
                   MP_P_VAR_BUFF *out)
{
    MP_FRAME frame;
    MP_COORD coord;
    MP_P_VAR_BUFF p;
    const double *pos;
    double mm[3];
    int k;

    if (m == NULL || aux == NULL || out == NULL)
        return ERROR;
    if (aux->dtype != MP_BASE_DTYPE && aux->dtype != MP_ROBO_DTYPE &&
        aux->dtype != MP_USER_DTYPE)
        return ERROR;
    if (posOverride != NULL) {
        pos = posOverride;
    } else {
        mm[0] = m[3];
        mm[1] = m[7];
        mm[2] = m[11];
        pos = mm;
    }
    for (k = 0; k < 3; ++k) {
        if (!(pos[k] > -2e6 && pos[k] < 2e6)) /* +-2 km fits a long in um */
            return ERROR;
    }
    frame.nx = m[0];
    frame.ox = m[1];
    frame.ax = m[2];
    frame.ny = m[4];
    frame.oy = m[5];
    frame.ay = m[6];
    frame.nz = m[8];
    frame.oz = m[9];
    frame.az = m[10];
    frame.px = pos[0] * 1000.0; /* mm -> um, the unit of MP_COORD x, y, z */
    frame.py = pos[1] * 1000.0;
    frame.pz = pos[2] * 1000.0;
    memset(&coord, 0, sizeof(coord));
    if (mpFrameToZYXeuler(&frame, &coord) != OK)
        return ERROR;

    p = *aux; /* keeps dtype, uf_no, tool_no, fig_ctrl and data[6..] (Re, external axes) */
    p.data[0] = coord.x;
    p.data[1] = coord.y;
    p.data[2] = coord.z;
    p.data[3] = coord.rx;
    p.data[4] = coord.ry;
    p.data[5] = coord.rz;
    *out = p;
    return OK;
}

int bpPVarToMatrix(const MP_P_VAR_BUFF *p, double m[12])
{
    MP_FRAME frame;
    MP_COORD coord;
    if (p == NULL || m == NULL || p->dtype == MP_PULSE_DTYPE)
        return ERROR;
    memset(&coord, 0, sizeof(coord));
    coord.x = p->data[0];
    coord.y = p->data[1];
    coord.z = p->data[2];
    coord.rx = p->data[3];
    coord.ry = p->data[4];
    coord.rz = p->data[5];
    if (mpZYXeulerToFrame(&coord, &frame) != OK)
        return ERROR;
    m[0] = frame.nx;
    m[1] = frame.ox;
    m[2] = frame.ax;
    m[3] = frame.px / 1000.0; /* um -> mm */
    m[4] = frame.ny;
    m[5] = frame.oy;
    m[6] = frame.ay;
    m[7] = frame.py / 1000.0;
    m[8] = frame.nz;
    m[9] = frame.oz;
    m[10] = frame.az;
    m[11] = frame.pz / 1000.0;
    return OK;
}
