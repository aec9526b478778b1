/**
 * bp_session.h - the PC's view of the controller: signs a connection in (the HELLO challenge),
 * answers requests (robot_link/PROTOCOL.md), keeps a journal of PICKs by session and sequence
 * number (the answer, so a resent request is never executed twice, and the pick's fate, so a PC
 * that lost events can ask), and queues events while no signed-in PC is connected. Independent
 * of sockets: the server feeds it lines.
 */
#ifndef BP_SESSION_H
#define BP_SESSION_H

#include "bp_config.h"
#include "bp_parser.h"
#include "bp_io.h"
#include "bp_hmac.h"

/** Fate of a journalled PICK (the JOURNAL answer's word, bpFateText). */
#define BP_FATE_REFUSED 0 /**< NAKed (a remembered reason) */
#define BP_FATE_WAITING 1 /**< ACKed, the job has not taken the pose */
#define BP_FATE_RUNNING 2 /**< the job took it */
#define BP_FATE_PICKED 3  /**< vacuum confirmed */
#define BP_FATE_PLACED 4  /**< finished: released at the place pose */
#define BP_FATE_FAILED 5  /**< finished: FAILED with a reason, then CLEAR */
#define BP_FATE_FAILING 6 /**< FAILED with a reason, its CLEAR still to come */

typedef struct {
    long seq;
    char session[BP_MAX_SESSION + 1];
    char answer[64];
    int fate;
    char reason[24];     /**< BP_FATE_FAILED */
    unsigned long order; /**< insertion order: the oldest finished entry is replaced first */
} BP_MEMO_ENTRY;

typedef struct {
    const BP_CONFIG *cfg;
    BP_HANDSHAKE hs;
    BP_MEMO_ENTRY memo[BP_MEMO_SIZE];
    int memoCount;
    unsigned long memoOrder;
    char session[BP_MAX_SESSION + 1]; /**< of the signed-in connection ("" before) */
    /* the connection */
    int signedIn;
    int helloTried;      /**< one HELLO per challenge */
    int closeAfter;      /**< set by HandleLine: close once the answer is sent */
    char nonce[2 * BP_NONCE_LEN + 1];
    BP_NONCE_SRC nonces;
    /* events */
    char evq[BP_EVQ_SIZE][BP_MAX_OUT];
    int evHead;
    int evCount;
    unsigned long evDropped;
    unsigned long executed; /**< picks stored (ACKed) since init */
} BP_SESSION;

/**
 * Initialise, and seed the nonces: the boot counter in D variable BP_DVAR_BOOT is incremented
 * (alarm 8012 when it cannot be, the nonces then rest on the other entropy) and mixed with
 * /dev/urandom where the platform has one.
 */
void bpSessionInit(BP_SESSION *s, const BP_CONFIG *cfg);

/**
 * A PC connected: a fresh nonce, not signed in. Writes the greeting and the challenge
 * (`HELLO 0 2 binpick-fs100` and `CHALLENGE 0 <nonce>`, with LFs) and returns their length.
 */
int bpSessionConnect(BP_SESSION *s, char *out, int cap);

/** The connection closed: the next one must sign in again. */
void bpSessionDisconnect(BP_SESSION *s);

/** Whether the current connection has signed in (events go only to such a one). */
int bpSessionSignedIn(const BP_SESSION *s);

/**
 * Handle one complete line (without LF). Writes the answer line (with LF) to out and returns
 * its length, or 0 when the line needs no answer. cap must be >= BP_MAX_OUT. Sets
 * s->closeAfter when the connection must be closed after the answer (a failed HELLO).
 */
int bpSessionHandleLine(BP_SESSION *s, const char *line, int len, char *out, int cap);

/** Answer for a line longer than BP_MAX_LINE (the server discards it up to its LF). */
int bpSessionTooLong(char *out, int cap);

/** The one line a connection gets while another PC holds the controller. */
int bpSessionInUse(char *out, int cap);

/** Poll the job handshake; events go to the queue and the journal. */
void bpSessionPoll(BP_SESSION *s);

/** Queue a line for the PC (oldest dropped when full). */
void bpSessionQueue(BP_SESSION *s, const char *line);

/** Oldest queued line or NULL; pop it once it is sent. */
const char *bpSessionPeek(const BP_SESSION *s);
void bpSessionPop(BP_SESSION *s);

/** The JOURNAL answer's word for a fate ("placed", ...). */
const char *bpFateText(int fate);

#endif
