/** bp_io.c - see bp_io.h. Every mp* return value is checked. */
#include <stdio.h>
#include <string.h>
#include "bp_io.h"
#include "bp_parser.h"
#include "bp_pose.h"
#include "bp_debug.h"

void bpIoInit(BP_HANDSHAKE *h)
{
    memset(h, 0, sizeof(*h));
}

static int getB(int n, int *v)
{
    MP_USR_VAR_INFO info;
    memset(&info, 0, sizeof(info));
    info.var_type = MP_VAR_B;
    info.var_no = n;
    if (mpGetUserVars(&info) != OK)
        return ERROR;
    *v = (int)info.val.b;
    return OK;
}

static int putB(int n, int v)
{
    MP_USR_VAR_INFO info;
    memset(&info, 0, sizeof(info));
    info.var_type = MP_VAR_B;
    info.var_no = n;
    info.val.b = (MP_B_VAR_BUFF)v;
    return mpPutUserVars(&info) == OK ? OK : ERROR;
}

static int getP(int n, MP_P_VAR_BUFF *p)
{
    MP_USR_VAR_INFO info;
    memset(&info, 0, sizeof(info));
    info.var_type = MP_VAR_P;
    info.var_no = n;
    if (mpGetUserVars(&info) != OK)
        return ERROR;
    *p = info.val.p;
    return OK;
}

static int putP(int n, const MP_P_VAR_BUFF *p)
{
    MP_USR_VAR_INFO info;
    memset(&info, 0, sizeof(info));
    info.var_type = MP_VAR_P;
    info.var_no = n;
    info.val.p = *p;
    return mpPutUserVars(&info) == OK ? OK : ERROR;
}

static int samePVar(const MP_P_VAR_BUFF *a, const MP_P_VAR_BUFF *b)
{
    int k;
    if (a->dtype != b->dtype || a->uf_no != b->uf_no || a->tool_no != b->tool_no ||
        a->fig_ctrl != b->fig_ctrl)
        return 0;
    for (k = 0; k < MP_GRP_AXES_NUM; ++k) {
        if (a->data[k] != b->data[k])
            return 0;
    }
    return 1;
}

/** The job took the pending pose (B010 back at 0): it becomes the active pick. */
static void promote(BP_HANDSHAKE *h)
{
    h->active = 1;
    h->activeSeq = h->pendingSeq;
    h->activeFailed = 0;
    h->pending = 0;
    bpLog(BP_LOG_INFO, "job took pick %ld", h->activeSeq);
}

int bpIoStorePick(BP_HANDSHAKE *h, const BP_CONFIG *cfg, long seq, const double m[12],
                  double approach)
{
    double pick[3];
    double appr[3];
    int rc, ready;
    MP_P_VAR_BUFF aux, pPick, pAppr, back;

    rc = bpCheckRotation(m, cfg->orthoTol);
    if (rc != BP_OK)
        return rc;
    pick[0] = m[3];
    pick[1] = m[7];
    pick[2] = m[11];
    bpApproachPoint(m, approach, appr);
    if (bpCheckWorkspace(pick, cfg) != BP_OK || bpCheckWorkspace(appr, cfg) != BP_OK)
        return BP_E_WORKSPACE;

    if (getB(BP_BVAR_POSE_READY, &ready) != OK) {
        bpAlarm(BP_ALM_HANDSHAKE, "BINPICK read B010 failed", 1);
        return BP_E_PVAR_WRITE;
    }
    if (ready != 0)
        return BP_E_BUSY;
    if (h->pending)
        promote(h); /* taken by the job since the last poll */
    /* Clear the flag explicitly before touching the poses. */
    if (putB(BP_BVAR_POSE_READY, 0) != OK) {
        bpAlarm(BP_ALM_HANDSHAKE, "BINPICK clear B010 failed", 2);
        return BP_E_PVAR_WRITE;
    }
    if (getP(BP_PVAR_AUX, &aux) != OK) {
        bpAlarm(BP_ALM_PVAR_WRITE, "BINPICK read P503 failed", 1);
        return BP_E_PVAR_WRITE;
    }
    if (bpMatrixToPVar(m, NULL, &aux, &pPick) != OK ||
        bpMatrixToPVar(m, appr, &aux, &pAppr) != OK) {
        bpAlarm(BP_ALM_PVAR_WRITE, "BINPICK pose conversion failed", 2);
        return BP_E_PVAR_WRITE;
    }
    if (putP(BP_PVAR_APPROACH, &pAppr) != OK || putP(BP_PVAR_PICK, &pPick) != OK) {
        bpAlarm(BP_ALM_PVAR_WRITE, "BINPICK write P501/P502 failed", 3);
        return BP_E_PVAR_WRITE;
    }
    if (getP(BP_PVAR_PICK, &back) != OK || !samePVar(&back, &pPick) ||
        getP(BP_PVAR_APPROACH, &back) != OK || !samePVar(&back, &pAppr)) {
        bpAlarm(BP_ALM_PVAR_WRITE, "BINPICK P501/P502 read-back", 4);
        return BP_E_PVAR_WRITE;
    }
    if (putB(BP_BVAR_POSE_READY, 1) != OK) {
        /* The flag's state is unknown: try to force it back to 0 so nothing moves. */
        if (putB(BP_BVAR_POSE_READY, 0) != OK)
            bpAlarm(BP_ALM_HANDSHAKE, "BINPICK B010 state unknown", 3);
        else
            bpAlarm(BP_ALM_HANDSHAKE, "BINPICK set B010 failed", 4);
        return BP_E_PVAR_WRITE;
    }
    h->pending = 1;
    h->pendingSeq = seq;
    bpLog(BP_LOG_INFO, "pick %ld stored in P%03d (approach %.1f mm)", seq, BP_PVAR_PICK,
          approach);
    return BP_OK;
}

static void emitLine(BP_EMIT_FN emit, void *ctx, const char *line)
{
    if (emit != NULL)
        emit(ctx, line);
}

static void forwardEvent(BP_HANDSHAKE *h, int code, BP_EMIT_FN emit, void *ctx)
{
    char line[64];
    long seq = h->active ? h->activeSeq : 0L;
    switch (code) {
    case BP_EV_PICKED:
        sprintf(line, "PICKED %ld\n", seq);
        break;
    case BP_EV_CLEAR:
        sprintf(line, "CLEAR %ld\n", seq);
        break;
    case BP_EV_PLACED:
        sprintf(line, "PLACED %ld\n", seq);
        break;
    case BP_EV_FAIL_VACUUM:
        sprintf(line, "FAILED %ld vacuum\n", seq);
        break;
    case BP_EV_FAIL_REACH:
        sprintf(line, "FAILED %ld unreachable\n", seq);
        break;
    case BP_EV_FAIL_WORKSPACE:
        sprintf(line, "FAILED %ld workspace\n", seq);
        bpAlarm(BP_ALM_WORKSPACE, "BINPICK P506 outside workspace", 1);
        break;
    default:
        sprintf(line, "FAILED %ld job_event_%d\n", seq, code);
        break;
    }
    emitLine(emit, ctx, line);
    bpLog(BP_LOG_INFO, "event %.*s", (int)strlen(line) - 1, line); /* without its LF */
    if (code == BP_EV_FAIL_VACUUM || code == BP_EV_FAIL_REACH || code > BP_EV_FAIL_REACH)
        h->activeFailed = 1;
    /* PLACED ends a pick; after a failure the CLEAR that follows it does. */
    if (code == BP_EV_PLACED || (code == BP_EV_CLEAR && h->activeFailed))
        h->active = 0;
}

int bpIoSendPose(BP_EMIT_FN emit, void *ctx)
{
    MP_P_VAR_BUFF p;
    double m[12];
    char body[BP_MAX_OUT];
    char line[BP_MAX_OUT + 16];
    if (getP(BP_PVAR_SENDPOSE, &p) != OK || bpPVarToMatrix(&p, m) != OK ||
        bpFormatMatrix(body, (int)sizeof(body), m, ' ') < 0) {
        bpLog(BP_LOG_ERROR, "SendPose: P%03d unreadable", BP_PVAR_SENDPOSE);
        return ERROR;
    }
    sprintf(line, "POSE 0 P%03d %s\n", BP_PVAR_SENDPOSE, body);
    emitLine(emit, ctx, line);
    bpLogMatrix(BP_LOG_INFO, "SendPose P500 (mm):", m);
    return OK;
}

int bpIoPickFromRegisters(BP_HANDSHAKE *h, const BP_CONFIG *cfg)
{
    double m[12];
    int k;
    MP_USR_VAR_INFO info;
    for (k = 0; k < 12; ++k) {
        memset(&info, 0, sizeof(info));
        info.var_type = MP_VAR_R;
        info.var_no = BP_RREG_MATRIX + k;
        if (mpGetUserVars(&info) != OK) {
            bpAlarm(BP_ALM_HANDSHAKE, "BINPICK read R registers failed", 5);
            return BP_E_REG_READ;
        }
        m[k] = (double)info.val.r;
    }
    bpLogMatrix(BP_LOG_INFO, "matrix from R000-R011 (mm):", m);
    return bpIoStorePick(h, cfg, 0L, m, cfg->defaultApproach);
}

void bpIoPoll(BP_HANDSHAKE *h, const BP_CONFIG *cfg, BP_EMIT_FN emit, void *ctx)
{
    int ready, event, k;
    MP_IO_INFO addr[2];
    USHORT level[2];

    if (getB(BP_BVAR_POSE_READY, &ready) != OK || getB(BP_BVAR_EVENT, &event) != OK) {
        if (h->pollErrors++ == 0)
            bpAlarm(BP_ALM_HANDSHAKE, "BINPICK poll B010/B011 failed", 6);
        return;
    }
    h->pollErrors = 0;
    if (h->pending && ready == 0)
        promote(h);
    if (event != BP_EV_NONE) {
        /* Forward once: acknowledge first, so a failed ack repeats nothing but the alarm. */
        if (putB(BP_BVAR_EVENT, BP_EV_NONE) != OK) {
            bpAlarm(BP_ALM_HANDSHAKE, "BINPICK ack B011 failed", 7);
        } else {
            forwardEvent(h, event, emit, ctx);
        }
    }

    addr[0].ulAddr = BP_SIG_SENDPOSE;
    addr[1].ulAddr = BP_SIG_RREG_PICK;
    if (mpReadIO(addr, level, 2) != OK) {
        bpLog(BP_LOG_ERROR, "mpReadIO(10030, 10035) failed");
        return;
    }
    for (k = 0; k < 2; ++k) {
        int rising = h->sigValid && level[k] != 0 && h->lastSig[k] == 0;
        h->lastSig[k] = level[k] != 0;
        if (!rising)
            continue;
        if (k == 0) {
            bpIoSendPose(emit, ctx);
        } else {
            char line[64];
            int rc = bpIoPickFromRegisters(h, cfg);
            if (rc == BP_OK)
                sprintf(line, "ACK 0 P%03d\n", BP_PVAR_PICK);
            else
                sprintf(line, "NAK 0 %s\n", bpReasonText(rc));
            emitLine(emit, ctx, line);
        }
    }
    h->sigValid = 1;
}
