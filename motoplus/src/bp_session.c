/** bp_session.c - see bp_session.h and robot_link/PROTOCOL.md. */
#include <stdio.h>
#include <string.h>
#include "bp_session.h"
#include "bp_debug.h"

void bpSessionInit(BP_SESSION *s, const BP_CONFIG *cfg)
{
    memset(s, 0, sizeof(*s));
    s->cfg = cfg;
    bpIoInit(&s->hs);
}

static const char *memoFind(const BP_SESSION *s, long seq)
{
    int k;
    for (k = 0; k < s->memoCount; ++k) {
        if (s->memo[k].seq == seq)
            return s->memo[k].answer;
    }
    return NULL;
}

static void memoPut(BP_SESSION *s, long seq, const char *answer)
{
    BP_MEMO_ENTRY *e = &s->memo[s->memoNext];
    size_t n = strlen(answer);
    if (n > sizeof(e->answer) - 1)
        n = sizeof(e->answer) - 1;
    e->seq = seq;
    memcpy(e->answer, answer, n);
    e->answer[n] = '\0';
    s->memoNext = (s->memoNext + 1) % BP_MEMO_SIZE;
    if (s->memoCount < BP_MEMO_SIZE)
        s->memoCount++;
}

static int copyOut(char *out, int cap, const char *text)
{
    int n = (int)strlen(text);
    if (n >= cap)
        return 0;
    memcpy(out, text, (size_t)n + 1);
    return n;
}

static int nak(char *out, int cap, long seq, int reason)
{
    char line[64];
    sprintf(line, "NAK %ld %s\n", seq, bpReasonText(reason));
    return copyOut(out, cap, line);
}

/** Transient failures may succeed when resent: they are not remembered. */
static int remembered(int reason)
{
    return reason != BP_E_BUSY && reason != BP_E_PVAR_WRITE;
}

static int handlePick(BP_SESSION *s, const BP_MSG *msg, int parseRc, char *out, int cap)
{
    char line[64];
    const char *old;
    int rc = parseRc;
    double approach = msg->hasApproach ? msg->approach : s->cfg->defaultApproach;

    old = memoFind(s, msg->seq);
    if (old != NULL) {
        bpLog(BP_LOG_INFO, "duplicate PICK %ld answered from memory", msg->seq);
        return copyOut(out, cap, old);
    }
    if (rc == BP_OK && !(approach >= 0.0 && approach <= s->cfg->maxApproach))
        rc = BP_E_PARSE;
    if (rc == BP_OK)
        rc = bpIoStorePick(&s->hs, s->cfg, msg->seq, msg->m, approach);
    if (rc == BP_OK) {
        sprintf(line, "ACK %ld P%03d\n", msg->seq, BP_PVAR_PICK);
        s->executed++;
    } else {
        sprintf(line, "NAK %ld %s\n", msg->seq, bpReasonText(rc));
        bpLog(BP_LOG_INFO, "PICK %ld refused: %s", msg->seq, bpReasonText(rc));
    }
    if (remembered(rc))
        memoPut(s, msg->seq, line);
    return copyOut(out, cap, line);
}

int bpSessionHandleLine(BP_SESSION *s, const char *line, int len, char *out, int cap)
{
    BP_MSG msg;
    char text[BP_MAX_OUT];
    int rc;

    if (out == NULL || cap < BP_MAX_OUT)
        return 0;
    out[0] = '\0';
    rc = bpParseLine(line, len, &msg);
    if (s->cfg->verbose >= BP_LOG_TRACE)
        bpLog(BP_LOG_TRACE, "line (%d bytes) -> type %d seq %ld rc %d", len, msg.type, msg.seq,
              rc);

    if (msg.type == BP_MSG_PICK && msg.seq >= 1 && (rc == BP_OK || rc == BP_E_NAN))
        return handlePick(s, &msg, rc, out, cap);
    if (msg.type == BP_MSG_THESIS) {
        if (rc == BP_OK)
            rc = bpIoStorePick(&s->hs, s->cfg, 0L, msg.m, s->cfg->defaultApproach);
        if (rc == BP_OK) {
            sprintf(text, "ACK 0 P%03d\n", BP_PVAR_PICK);
            s->executed++;
            return copyOut(out, cap, text);
        }
        return nak(out, cap, 0L, rc);
    }
    if (rc != BP_OK)
        return nak(out, cap, msg.seq, rc);

    switch (msg.type) {
    case BP_MSG_HELLO:
        if (msg.version != BP_PROTOCOL_VERSION)
            return nak(out, cap, msg.seq, BP_E_VERSION);
        if (msg.session[0] != '\0' && strcmp(msg.session, s->session) != 0) {
            /* A new PC session: its sequence numbers start over. */
            if (s->session[0] != '\0' || s->memoCount > 0)
                bpLog(BP_LOG_INFO, "new session '%s': duplicate memory cleared", msg.session);
            strcpy(s->session, msg.session);
            s->memoCount = 0;
            s->memoNext = 0;
        }
        sprintf(text, "HELLO %ld %d binpick-fs100\n", msg.seq, BP_PROTOCOL_VERSION);
        return copyOut(out, cap, text);
    case BP_MSG_STATUS:
        if (msg.seq == 0)
            return 0;
        sprintf(text, "STATUS %ld pending=%ld active=%ld queued=%d\n", msg.seq,
                s->hs.pending ? s->hs.pendingSeq : 0L, s->hs.active ? s->hs.activeSeq : 0L,
                s->evCount);
        return copyOut(out, cap, text);
    case BP_MSG_HEARTBEAT:
        if (msg.seq == 0)
            return 0;
        sprintf(text, "HEARTBEAT %ld\n", msg.seq);
        return copyOut(out, cap, text);
    default:
        return nak(out, cap, msg.seq, BP_E_PARSE);
    }
}

int bpSessionTooLong(char *out, int cap)
{
    return copyOut(out, cap, "NAK 0 too_long\n");
}

int bpSessionBanner(char *out, int cap)
{
    char text[64];
    sprintf(text, "HELLO 0 %d binpick-fs100\n", BP_PROTOCOL_VERSION);
    return copyOut(out, cap, text);
}

void bpSessionQueue(BP_SESSION *s, const char *line)
{
    int slot;
    if (s->evCount == BP_EVQ_SIZE) {
        s->evHead = (s->evHead + 1) % BP_EVQ_SIZE;
        s->evCount--;
        s->evDropped++;
        bpLog(BP_LOG_ERROR, "event queue full: oldest event dropped");
    }
    slot = (s->evHead + s->evCount) % BP_EVQ_SIZE;
    strncpy(s->evq[slot], line, BP_MAX_OUT - 1);
    s->evq[slot][BP_MAX_OUT - 1] = '\0';
    s->evCount++;
}

const char *bpSessionPeek(const BP_SESSION *s)
{
    return s->evCount > 0 ? s->evq[s->evHead] : NULL;
}

void bpSessionPop(BP_SESSION *s)
{
    if (s->evCount > 0) {
        s->evHead = (s->evHead + 1) % BP_EVQ_SIZE;
        s->evCount--;
    }
}

static void queueEmit(void *ctx, const char *line)
{
    bpSessionQueue((BP_SESSION *)ctx, line);
}

void bpSessionPoll(BP_SESSION *s)
{
    bpIoPoll(&s->hs, s->cfg, queueEmit, s);
}
