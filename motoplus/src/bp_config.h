/**
 * bp_config.h - numbers shared by the MotoPlus application, the INFORM jobs (motoplus/jobs/)
 * and the PC protocol (robot_link/PROTOCOL.md). Change them together.
 *
 * Units inside: mm and radians. Robot units (0.001 mm, 0.0001 deg) only at the mp* interface.
 */
#ifndef BP_CONFIG_H
#define BP_CONFIG_H

/** Protocol version answered in HELLO (robot_link/PROTOCOL.md). */
#define BP_PROTOCOL_VERSION 1
/** Longest accepted line without its LF (and optional CR). */
#define BP_MAX_LINE 255
/** Longest answer or event line including LF and NUL. */
#define BP_MAX_OUT 320

/** Position variables. */
#define BP_PVAR_SENDPOSE 500 /**< thesis: signal 10030 sends it to the PC as a matrix */
#define BP_PVAR_PICK 501     /**< pick pose (socket matrix, R registers, thesis line) */
#define BP_PVAR_APPROACH 502 /**< pick pose shifted back along the tool's approach axis */
#define BP_PVAR_AUX 503      /**< template: its type, figure, tool, user frame, ext. axes */
#define BP_PVAR_PLACE 504    /**< taught place pose (used by the job only) */
#define BP_PVAR_CLEAR 505    /**< taught pose out of the camera's view (job only) */
#define BP_PVAR_JOB_PICK 506 /**< the job's copy of P501 (so P501 may be rewritten) */
#define BP_PVAR_JOB_APPR 507 /**< the job's copy of P502 */

/** Byte variables: the handshake between application and job. */
#define BP_BVAR_POSE_READY 10 /**< app sets 1 after P501/P502 are written; job clears when taken */
#define BP_BVAR_EVENT 11      /**< job writes an event code, app answers by writing 0 */

/** Event codes the job writes into B011. */
#define BP_EV_NONE 0
#define BP_EV_PICKED 1
#define BP_EV_CLEAR 2
#define BP_EV_PLACED 3
#define BP_EV_FAIL_VACUUM 4
#define BP_EV_FAIL_REACH 5

/** Real registers R000..R011 hold a matrix (thesis order) for signal 10035. */
#define BP_RREG_MATRIX 0

/** Universal I/O (logical addresses, docs/yaskawa.md "Universal I/O"). */
#define BP_SIG_SENDPOSE 10030UL  /**< thesis: P500 -> PC */
#define BP_SIG_RREG_PICK 10035UL /**< thesis: R registers -> P501 */
#define BP_OUT_VACUUM 10010UL    /**< OT#(1) vacuum valve */
#define BP_IN_VACUUM_OK 10UL     /**< IN#(1) vacuum switch */
#define BP_IN_STOP 11UL          /**< IN#(2) ends BINPICK's loop */

/** Alarm numbers raised by the application (MotoROS style: 8000 + n). */
#define BP_ALM_PVAR_WRITE 8010
#define BP_ALM_HANDSHAKE 8011
#define BP_ALM_SERVER 8012

/** Remembered answers for duplicate sequence numbers. */
#define BP_MEMO_SIZE 32
/** Lines queued while no PC is connected. */
#define BP_EVQ_SIZE 32

typedef struct {
    unsigned short port;    /**< TCP port; 0 = ephemeral (host tests only) */
    unsigned long bindAddr; /**< IPv4 address in host order; 0 = INADDR_ANY */
    double boxMin[3];       /**< workspace box [mm] in the P variables' frame */
    double boxMax[3];
    double orthoTol;        /**< max |R^T R - I| entry */
    double defaultApproach; /**< [mm] when PICK has no approach_mm */
    double maxApproach;     /**< [mm] */
    int heartbeatMs;        /**< controller HEARTBEAT 0 after this long without output */
    int pollMs;             /**< handshake poll period */
    int verbose;            /**< debug output level: 0 errors, 1 info, 2 every line */
} BP_CONFIG;

/** The configuration used by mpUsrRoot's tasks (set before mpUsrRoot on the host). */
extern BP_CONFIG g_bpConfig;

void bpConfigDefaults(BP_CONFIG *cfg);

#endif
