/**
 * bp_session.h - one PC's view of the controller: answers requests (robot_link/PROTOCOL.md),
 * remembers answers by sequence number so a resent request is never executed twice, and queues
 * events while no PC is connected. Independent of sockets: the server feeds it lines.
 */
#ifndef BP_SESSION_H
#define BP_SESSION_H

#include "bp_config.h"
#include "bp_parser.h"
#include "bp_io.h"

typedef struct {
    long seq;
    char answer[64];
} BP_MEMO_ENTRY;

typedef struct {
    const BP_CONFIG *cfg;
    BP_HANDSHAKE hs;
    BP_MEMO_ENTRY memo[BP_MEMO_SIZE];
    int memoCount;
    int memoNext;
    char session[BP_MAX_SESSION + 1];
    char evq[BP_EVQ_SIZE][BP_MAX_OUT];
    int evHead;
    int evCount;
    unsigned long evDropped;
    unsigned long executed; /**< picks stored (ACKed) since init */
} BP_SESSION;

void bpSessionInit(BP_SESSION *s, const BP_CONFIG *cfg);

/**
 * Handle one complete line (without LF). Writes the answer line (with LF) to out and returns
 * its length, or 0 when the line needs no answer. cap must be >= BP_MAX_OUT.
 */
int bpSessionHandleLine(BP_SESSION *s, const char *line, int len, char *out, int cap);

/** Answer for a line longer than BP_MAX_LINE (the server discards it up to its LF). */
int bpSessionTooLong(char *out, int cap);

/** The unsolicited greeting sent when a PC connects. */
int bpSessionBanner(char *out, int cap);

/** Poll the job handshake; events go to the queue. */
void bpSessionPoll(BP_SESSION *s);

/** Queue a line for the PC (oldest dropped when full). */
void bpSessionQueue(BP_SESSION *s, const char *line);

/** Oldest queued line or NULL; pop it once it is sent. */
const char *bpSessionPeek(const BP_SESSION *s);
void bpSessionPop(BP_SESSION *s);

#endif
