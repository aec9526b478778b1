/**
 * bp_io.h - the I/O handshake between the application and the INFORM job BINPICK, and the
 * thesis' signal functions (10030: P500 -> PC, 10035: R registers -> P501).
 *
 * Safety rule: the job moves only after "pose ready" (B010) is 1, and the
 * application sets it only after P502 and P501 are written and read back. Any failed mp* call
 * leaves B010 at 0, raises an alarm and is reported as pvar_write (reg_read when the R
 * registers of signal 10035 cannot be read).
 */
#ifndef BP_IO_H
#define BP_IO_H

#include "motoPlus.h"
#include "bp_config.h"

/** Receives one complete line (with LF) to send to the PC. */
typedef void (*BP_EMIT_FN)(void *ctx, const char *line);

typedef struct {
    int pending;     /**< a pose is written and B010 = 1, the job has not taken it */
    long pendingSeq;
    int active;      /**< the job took the pose and has not finished it */
    long activeSeq;
    int activeFailed;
    int lastSig[2];  /**< last seen level of 10030 and 10035 (edge detection) */
    int sigValid;
    int pollErrors;  /**< consecutive failed polls (alarm once) */
} BP_HANDSHAKE;

void bpIoInit(BP_HANDSHAKE *h);

/**
 * Check and store a pick: rotation, workspace (pick and approach point), B010 free, then
 * P502 (approach) and P501 (pick) from the auxiliary variable P503, read back, and B010 = 1.
 * Returns BP_OK or a reason (BP_E_NOT_ORTHONORMAL, BP_E_NAN, BP_E_WORKSPACE, BP_E_BUSY,
 * BP_E_PVAR_WRITE).
 */
int bpIoStorePick(BP_HANDSHAKE *h, const BP_CONFIG *cfg, long seq, const double m[12],
                  double approach);

/**
 * One poll: notice that the job took the pose, forward the job's event (B011) as a line and
 * acknowledge it, and run the thesis functions on rising edges of 10030 and 10035.
 */
void bpIoPoll(BP_HANDSHAKE *h, const BP_CONFIG *cfg, BP_EMIT_FN emit, void *ctx);

/** Thesis SendPose: P500 as a matrix, emitted as `POSE 0 P500 <12 numbers>` and printed. */
int bpIoSendPose(BP_EMIT_FN emit, void *ctx);

/**
 * Thesis: matrix from R000..R011 -> P501 (with the approach P502 and pose ready). Returns what
 * bpIoStorePick returns, or BP_E_REG_READ (alarm raised, nothing written) when an R register
 * cannot be read.
 */
int bpIoPickFromRegisters(BP_HANDSHAKE *h, const BP_CONFIG *cfg);

#endif
