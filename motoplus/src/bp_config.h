/**
 * bp_config.h - numbers shared by the MotoPlus application, the INFORM jobs (motoplus/jobs/)
 * and the PC protocol (robot_link/PROTOCOL.md). Change them together.
 *
 * Units inside: mm and radians. Robot units (0.001 mm, 0.0001 deg) only at the mp* interface.
 */
#ifndef BP_CONFIG_H
#define BP_CONFIG_H

/** Protocol version answered in HELLO (robot_link/PROTOCOL.md). */
#define BP_PROTOCOL_VERSION 2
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
#define BP_EV_FAIL_WORKSPACE 6 /**< the job refused a target outside its box (D020..D025) */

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
#define BP_ALM_WORKSPACE 8013  /**< the job refused a target outside the workspace box */
#define BP_ALM_PVAR_RANGE 8014 /**< simulator: an HSES P-variable write with numbers out of range */

/** Largest |X|, |Y|, |Z| [0.001 mm] and |Rx|, |Ry|, |Rz| [0.0001 deg] a P variable may hold. */
#define BP_PVAR_MAX_POS 10000000L
#define BP_PVAR_MAX_ROT 1800000L

/**
 * D020..D025: the workspace box the job checks before it moves (X min, X max, Y min, Y max,
 * Z min, Z max in 0.001 mm, bounds included), as a cube interference zone would. The
 * application writes its box there when it starts; without the application (HSES), set them.
 */
#define BP_DVAR_BOX 20

/** D variable the job uses for the element it checks (GETE). */
#define BP_DVAR_SCRATCH 19

/** D variable holding the boot counter that makes every start's nonces new (bp_hmac.h). */
#define BP_DVAR_BOOT 10

/** Listen backlog: connections waiting to be accepted (and refused) while one is served. */
#define BP_LISTEN_BACKLOG 8

/** Shared secret of the HELLO challenge: its length in bytes (PROTOCOL.md "Authentication"). */
#define BP_SECRET_MIN 16
#define BP_SECRET_MAX 128

/** The controller's configuration file (bpConfigLoad). The drive name is the SDK's. */
#define BP_CONFIG_PATH "MPRAM1:0/BINPICK.CFG"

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
    int pcTimeoutMs;        /**< a signed-in PC silent this long is dropped (frees the slot) */
    int authTimeoutMs;      /**< a connection not signed in after this long is dropped */
    unsigned char secret[BP_SECRET_MAX]; /**< HELLO key; never logged, never sent */
    int secretLen;          /**< 0: no secret configured, every HELLO is refused */
} BP_CONFIG;

/** The configuration used by mpUsrRoot's tasks (set before mpUsrRoot on the host). */
extern BP_CONFIG g_bpConfig;

/**
 * The configuration file mpUsrRoot loads into g_bpConfig (BP_CONFIG_PATH on the controller;
 * NULL in the host build, whose simulator and tests set g_bpConfig directly).
 */
extern const char *g_bpConfigFile;

void bpConfigDefaults(BP_CONFIG *cfg);

/**
 * Take the secret from text (a file's content): trailing CR, LF, SP and TAB are dropped; the rest
 * must be BP_SECRET_MIN..BP_SECRET_MAX bytes. Returns OK, or ERROR with the reason in err (which
 * never quotes the secret).
 */
int bpConfigSetSecret(BP_CONFIG *cfg, const char *text, int len, char *err, int errCap);

/** bpConfigSetSecret with the whole content of the file at path (at most 1 KB). */
int bpConfigReadSecretFile(BP_CONFIG *cfg, const char *path, char *err, int errCap);

/**
 * Parse a configuration file's text: one `key value` per line, `#` starts a comment. Keys:
 * port, heartbeat_ms, pc_timeout_ms, auth_timeout_ms, verbose, workspace (x0 x1 y0 y1 z0 z1,
 * mm), secret (the rest of the line) and secret_file (a path). An unknown key or a bad value is
 * an error naming the line and key. Returns OK or ERROR (err set, cfg partly changed).
 */
int bpConfigParse(BP_CONFIG *cfg, const char *text, int len, char *err, int errCap);

/** bpConfigParse of the file at path (at most 8 KB). */
int bpConfigLoad(BP_CONFIG *cfg, const char *path, char *err, int errCap);

#endif
