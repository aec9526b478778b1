/** bp_session.c - see bp_session.h and robot_link/PROTOCOL.md. */
#include <stdio.h>
#include <string.h>
#include "bp_session.h"
#include "bp_debug.h"

/** Increment the boot counter in its D variable; returns the new value (0 when it failed). */
static unsigned long nextBoot(void)
{
    MP_USR_VAR_INFO info;
    memset(&info, 0, sizeof(info));
    info.var_type = MP_VAR_D;
    info.var_no = BP_DVAR_BOOT;
    if (mpGetUserVars(&info) != OK) {
        bpAlarm(BP_ALM_SERVER, "BINPICK boot counter read failed", 3);
        return 0UL;
    }
    info.val.d = (MP_D_VAR_BUFF)(((unsigned long)info.val.d + 1UL) & 0x7FFFFFFFUL);
    if (mpPutUserVars(&info) != OK) {
        bpAlarm(BP_ALM_SERVER, "BINPICK boot counter write failed", 4);
        return 0UL;
    }
    return (unsigned long)info.val.d;
}

/** The job checks its targets against D020..D025: give it this application's box. */
static void writeBox(const BP_CONFIG *cfg)
{
    MP_USR_VAR_INFO info;
    int k;
    for (k = 0; k < 6; ++k) {
        double mm = (k % 2 == 0) ? cfg->boxMin[k / 2] : cfg->boxMax[k / 2];
        memset(&info, 0, sizeof(info));
        info.var_type = MP_VAR_D;
        info.var_no = BP_DVAR_BOX + k;
        info.val.d = (MP_D_VAR_BUFF)(mm * 1000.0 + (mm >= 0.0 ? 0.5 : -0.5));
        if (mpPutUserVars(&info) != OK) {
            bpAlarm(BP_ALM_SERVER, "BINPICK workspace D020-D025 write failed", 6);
            return;
        }
    }
}

void bpSessionInit(BP_SESSION *s, const BP_CONFIG *cfg)
{
    unsigned char extra[32];
    int got = 0;
    FILE *f;
    memset(s, 0, sizeof(*s));
    s->cfg = cfg;
    bpIoInit(&s->hs);
    f = fopen("/dev/urandom", "rb");
    if (f != NULL) {
        got = (int)fread(extra, 1, sizeof(extra), f);
        if (fclose(f) != 0)
            got = 0;
    }
    bpNonceSeed(&s->nonces, nextBoot(), got > 0 ? extra : NULL, got);
    writeBox(cfg);
    memset(extra, 0, sizeof(extra));
    if (cfg->secretLen == 0)
        bpLog(BP_LOG_ERROR, "no secret configured: every HELLO is refused");
}

const char *bpFateText(int fate)
{
    switch (fate) {
    case BP_FATE_REFUSED: return "refused";
    case BP_FATE_WAITING: return "waiting";
    case BP_FATE_RUNNING: return "running";
    case BP_FATE_PICKED: return "picked";
    case BP_FATE_PLACED: return "placed";
    case BP_FATE_FAILED: return "failed";
    case BP_FATE_FAILING: return "failing";
    default: return "unknown";
    }
}

static int inProgress(int fate)
{
    return fate == BP_FATE_WAITING || fate == BP_FATE_RUNNING || fate == BP_FATE_PICKED ||
           fate == BP_FATE_FAILING;
}

static BP_MEMO_ENTRY *memoFind(BP_SESSION *s, const char *session, long seq)
{
    int k;
    for (k = 0; k < s->memoCount; ++k) {
        if (s->memo[k].seq == seq && strcmp(s->memo[k].session, session) == 0)
            return &s->memo[k];
    }
    return NULL;
}

/** A new entry: a free slot, else the oldest entry of a finished pick (never one in progress). */
static void memoPut(BP_SESSION *s, long seq, const char *answer, int fate)
{
    BP_MEMO_ENTRY *e = NULL;
    size_t n = strlen(answer);
    int k;
    if (s->memoCount < BP_MEMO_SIZE) {
        e = &s->memo[s->memoCount++];
    } else {
        for (k = 0; k < BP_MEMO_SIZE; ++k) {
            if (!inProgress(s->memo[k].fate) && (e == NULL || s->memo[k].order < e->order))
                e = &s->memo[k];
        }
        if (e == NULL)
            return; /* cannot happen: at most two picks are in progress */
    }
    if (n > sizeof(e->answer) - 1)
        n = sizeof(e->answer) - 1;
    e->seq = seq;
    strcpy(e->session, s->session);
    memcpy(e->answer, answer, n);
    e->answer[n] = '\0';
    e->fate = fate;
    e->reason[0] = '\0';
    e->order = ++s->memoOrder;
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
    const BP_MEMO_ENTRY *old;
    int rc = parseRc;
    double approach = msg->hasApproach ? msg->approach : s->cfg->defaultApproach;

    old = memoFind(s, s->session, msg->seq);
    if (old != NULL) {
        bpLog(BP_LOG_INFO, "duplicate PICK %ld answered from memory", msg->seq);
        return copyOut(out, cap, old->answer);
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
        memoPut(s, msg->seq, line, rc == BP_OK ? BP_FATE_WAITING : BP_FATE_REFUSED);
    return copyOut(out, cap, line);
}

/** HELLO seq 2 session mac: one attempt per challenge; any failure closes the connection. */
static int handleHello(BP_SESSION *s, const BP_MSG *msg, char *out, int cap)
{
    char expect[2 * BP_SHA256_LEN + 1];
    char text[64];
    int reason = BP_OK;

    if (s->helloTried) {
        reason = BP_E_AUTH;
        bpLog(BP_LOG_INFO, "second HELLO on one connection refused");
    } else if (msg->version != BP_PROTOCOL_VERSION) {
        reason = BP_E_VERSION;
        bpLog(BP_LOG_INFO, "HELLO with protocol version %d refused", msg->version);
    } else if (s->cfg->secretLen == 0) {
        reason = BP_E_AUTH;
        bpLog(BP_LOG_ERROR, "HELLO refused: no secret configured");
    } else if (msg->session[0] == '\0' || msg->mac[0] == '\0') {
        reason = BP_E_AUTH;
        bpLog(BP_LOG_INFO, "HELLO without session or answer refused");
    } else {
        bpHelloMac(s->cfg->secret, s->cfg->secretLen, s->nonce, msg->session, msg->version,
                   expect);
        if (!bpEqualConstTime(expect, msg->mac, BP_MAC_HEX)) {
            reason = BP_E_AUTH;
            bpLog(BP_LOG_INFO, "HELLO with a wrong answer refused (session '%s')", msg->session);
        }
        memset(expect, 0, sizeof(expect));
    }
    s->helloTried = 1;
    s->nonce[0] = '\0'; /* used: never valid again */
    if (reason != BP_OK) {
        s->closeAfter = 1;
        return nak(out, cap, msg->seq, reason);
    }
    s->signedIn = 1;
    if (strcmp(s->session, msg->session) != 0)
        bpLog(BP_LOG_INFO, "session '%s' signed in (journal kept)", msg->session);
    strcpy(s->session, msg->session);
    sprintf(text, "HELLO %ld %d binpick-fs100\n", msg->seq, BP_PROTOCOL_VERSION);
    return copyOut(out, cap, text);
}

static int handleJournal(BP_SESSION *s, const BP_MSG *msg, char *out, int cap)
{
    char text[BP_MAX_OUT];
    const BP_MEMO_ENTRY *e = memoFind(s, s->session, msg->target);
    int fate = e != NULL ? e->fate : -1;
    if (fate == BP_FATE_WAITING && s->hs.active && s->hs.activeSeq == msg->target)
        fate = BP_FATE_RUNNING;
    if (fate == BP_FATE_FAILED || fate == BP_FATE_FAILING || fate == BP_FATE_REFUSED) {
        /* the reason: FAILED's, or the NAK's last word */
        const char *why = e->reason;
        if (fate == BP_FATE_REFUSED) {
            const char *sp = strrchr(e->answer, ' ');
            why = sp != NULL ? sp + 1 : "parse";
        }
        sprintf(text, "JOURNAL %ld %ld %s %.*s\n", msg->seq, msg->target, bpFateText(fate),
                (int)strcspn(why, "\n"), why);
    } else {
        sprintf(text, "JOURNAL %ld %ld %s\n", msg->seq, msg->target, bpFateText(fate));
    }
    return copyOut(out, cap, text);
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

    /* Everything that changes state needs a signed-in connection (PROTOCOL.md section 3). */
    if (!s->signedIn && (msg.type == BP_MSG_PICK || msg.type == BP_MSG_THESIS ||
                         msg.type == BP_MSG_JOURNAL)) {
        bpLog(BP_LOG_INFO, "request before HELLO refused");
        return nak(out, cap, msg.seq, BP_E_AUTH);
    }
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
    if (rc != BP_OK) {
        if (msg.type == BP_MSG_HELLO && !s->signedIn) {
            s->helloTried = 1; /* a malformed HELLO uses up the challenge too */
            s->nonce[0] = '\0';
            s->closeAfter = 1;
        }
        return nak(out, cap, msg.seq, rc);
    }

    switch (msg.type) {
    case BP_MSG_HELLO:
        return handleHello(s, &msg, out, cap);
    case BP_MSG_JOURNAL:
        return handleJournal(s, &msg, out, cap);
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

int bpSessionInUse(char *out, int cap)
{
    return copyOut(out, cap, "NAK 0 in_use\n");
}

int bpSessionConnect(BP_SESSION *s, char *out, int cap)
{
    char text[128];
    s->signedIn = 0;
    s->helloTried = 0;
    s->closeAfter = 0;
    bpNonceNext(&s->nonces, s->cfg->secret, s->cfg->secretLen, s->nonce);
    sprintf(text, "HELLO 0 %d binpick-fs100\nCHALLENGE 0 %s\n", BP_PROTOCOL_VERSION, s->nonce);
    return copyOut(out, cap, text);
}

void bpSessionDisconnect(BP_SESSION *s)
{
    s->signedIn = 0;
    s->helloTried = 0;
    s->closeAfter = 0;
    s->nonce[0] = '\0';
}

int bpSessionSignedIn(const BP_SESSION *s)
{
    return s->signedIn;
}

/**
 * The journal follows the job's events, for the pick in progress with that seq. A failed pick
 * is failing from its FAILED and finished (failed) at the CLEAR after it, as the PC counts it.
 */
static void journalEvent(BP_SESSION *s, const char *line)
{
    const char *p = strchr(line, ' ');
    size_t w = p != NULL ? (size_t)(p - line) : 0;
    long seq = 0;
    int i;
    BP_MEMO_ENTRY *e = NULL;
    if (p == NULL)
        return;
    ++p;
    while (*p >= '0' && *p <= '9' && seq <= BP_MAX_SEQ)
        seq = seq * 10 + (*p++ - '0');
    if (seq == 0)
        return; /* thesis pose or an answer: no journal */
    for (i = 0; i < s->memoCount; ++i) {
        BP_MEMO_ENTRY *m = &s->memo[i];
        if (m->seq == seq && inProgress(m->fate) && (e == NULL || m->order > e->order))
            e = m;
    }
    if (e == NULL)
        return;
    if (w == 6 && strncmp(line, "PICKED", w) == 0) {
        e->fate = BP_FATE_PICKED;
    } else if (w == 6 && strncmp(line, "PLACED", w) == 0) {
        e->fate = BP_FATE_PLACED;
    } else if (w == 5 && strncmp(line, "CLEAR", w) == 0) {
        if (e->fate == BP_FATE_FAILING)
            e->fate = BP_FATE_FAILED;
    } else if (w == 6 && strncmp(line, "FAILED", w) == 0) {
        size_t n;
        if (*p == ' ')
            ++p;
        n = strcspn(p, "\n");
        if (n > sizeof(e->reason) - 1)
            n = sizeof(e->reason) - 1;
        memcpy(e->reason, p, n);
        e->reason[n] = '\0';
        if (e->reason[0] == '\0')
            strcpy(e->reason, "failed");
        e->fate = BP_FATE_FAILING;
    }
}

void bpSessionQueue(BP_SESSION *s, const char *line)
{
    int slot;
    journalEvent(s, line);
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
