/**
 * bp_server.c - see bp_server.h. Pattern from MotoROS (docs/yaskawa.md "Sockets: the server
 * pattern": socket, bind, listen, select, accept, TCP_NODELAY, recv loop closing on recv <= 0),
 * without its known bugs: partial data is appended byte by byte into a char buffer with an
 * explicit length, and recv == 0 closes.
 */
#include <stdio.h>
#include <string.h>
#include "motoPlus.h"
#include "bp_server.h"
#include "bp_debug.h"

static volatile int g_stop;
static BP_SESSION g_session;

void bpServerRequestStop(void) { g_stop = 1; }
void bpServerClearStop(void) { g_stop = 0; }
BP_SESSION *bpServerSession(void) { return &g_session; }

static int msToTicks(int ms)
{
    int rtc = mpGetRtc();
    if (rtc <= 0)
        rtc = 1;
    return (ms + rtc - 1) / rtc;
}

/**
 * Wait ms (rounded up to ticks). A failed mpTaskDelay is logged once per run of failures, so a
 * loop that retries without the delay does not also flood the console; *failed holds the state.
 */
static void delayMs(int ms, int *failed)
{
    if (mpTaskDelay(msToTicks(ms)) != OK) {
        if (!*failed)
            bpLog(BP_LOG_ERROR, "mpTaskDelay(%d ms) failed", ms);
        *failed = 1;
    } else {
        *failed = 0;
    }
}

/** Send all of buf; returns OK or ERROR (peer gone). */
static int sendAll(int fd, const char *buf, int len)
{
    int done = 0;
    while (done < len) {
        int n = mpSend(fd, buf + done, len - done, 0);
        if (n <= 0)
            return ERROR;
        done += n;
    }
    return OK;
}

static int openListener(const BP_CONFIG *cfg)
{
    struct sockaddr_in addr;
    int fd, one = 1;

    fd = mpSocket(AF_INET, SOCK_STREAM, 0);
    if (fd < 0)
        return ERROR;
    if (mpSetsockopt(fd, SOL_SOCKET, SO_REUSEADDR, (char *)&one, (int)sizeof(one)) != OK)
        bpLog(BP_LOG_ERROR, "SO_REUSEADDR failed (continuing)");
    memset(&addr, 0, sizeof(addr));
    addr.sin_family = AF_INET;
    addr.sin_port = mpHtons(cfg->port);
    addr.sin_addr.s_addr = mpHtonl(cfg->bindAddr);
    if (mpBind(fd, (struct sockaddr *)&addr, (int)sizeof(addr)) != OK ||
        mpListen(fd, BP_LISTEN_BACKLOG) != OK) {
        if (mpClose(fd) != OK)
            bpLog(BP_LOG_ERROR, "close of failed listener failed");
        return ERROR;
    }
    return fd;
}

/** State of the served connection. */
typedef struct {
    int fd;
    int lineLen;
    int discarding;
    int silentMs;         /**< since the last byte from the PC (counted in idle polls) */
    int connectedMs;      /**< since accept, until signed in (idle polls) */
    long unsignedLines;   /**< lines received before signing in */
    long unsignedBytes;
    unsigned long refused; /**< other connections refused while this one was served */
} BP_CLIENT;

/** Lines and bytes a connection may send before it signs in (a trickle cannot hold the slot). */
#define BP_UNSIGNED_MAX_LINES 16
#define BP_UNSIGNED_MAX_BYTES 4096

static void closeClient(BP_CLIENT *c, const char *why)
{
    if (c->fd >= 0) {
        if (mpClose(c->fd) != OK)
            bpLog(BP_LOG_ERROR, "mpClose(client) failed");
        bpLog(BP_LOG_INFO, "PC connection closed (%s); %lu other connections refused meanwhile",
              why, c->refused);
        bpSessionDisconnect(&g_session);
    }
    c->fd = -1;
    c->lineLen = 0; /* a partial line of a closed connection is dropped, never executed */
    c->discarding = 0;
    c->silentMs = 0;
    c->connectedMs = 0;
    c->unsignedLines = 0;
    c->unsignedBytes = 0;
    c->refused = 0;
}

/** A connection while another is served: one line with the reason, then closed. */
static void refuse(BP_CLIENT *c, int fd)
{
    char line[32];
    int k = bpSessionInUse(line, (int)sizeof(line));
    if (sendAll(fd, line, k) != OK)
        bpLog(BP_LOG_TRACE, "refused connection gone before its answer");
    if (mpClose(fd) != OK)
        bpLog(BP_LOG_ERROR, "mpClose(refused) failed");
    if (c->refused++ == 0)
        bpLog(BP_LOG_INFO, "a PC is connected: other connections are refused (in_use)");
}

/** Feed received bytes to the session; returns 0 when the connection was closed. */
static int onBytes(BP_CLIENT *c, const char *chunk, int got, char *lineBuf, char *answer,
                   int *idleMs)
{
    int k;
    if (!bpSessionSignedIn(&g_session)) {
        c->unsignedBytes += got;
        if (c->unsignedBytes > BP_UNSIGNED_MAX_BYTES) {
            closeClient(c, "too much before HELLO");
            return 0;
        }
    }
    for (k = 0; k < got && c->fd >= 0; ++k) {
        char ch = chunk[k];
        int alen = 0;
        if (ch == '\n') {
            if (!bpSessionSignedIn(&g_session) &&
                ++c->unsignedLines > BP_UNSIGNED_MAX_LINES) {
                closeClient(c, "too many lines before HELLO");
                return 0;
            }
            if (c->discarding)
                alen = bpSessionTooLong(answer, BP_MAX_OUT);
            else
                alen = bpSessionHandleLine(&g_session, lineBuf, c->lineLen, answer, BP_MAX_OUT);
            c->lineLen = 0;
            c->discarding = 0;
            if (alen > 0) {
                if (sendAll(c->fd, answer, alen) != OK) {
                    closeClient(c, "send failed");
                    return 0;
                }
                *idleMs = 0;
            }
            if (g_session.closeAfter) {
                closeClient(c, "HELLO refused");
                return 0;
            }
        } else if (!c->discarding) {
            /* room for BP_MAX_LINE characters plus a CR */
            if (c->lineLen < BP_MAX_LINE + 1)
                lineBuf[c->lineLen++] = ch;
            else
                c->discarding = 1;
        }
    }
    return c->fd >= 0;
}

int bpServerTask(void)
{
    const BP_CONFIG *cfg = &g_bpConfig;
    int listenFd = -1;
    BP_CLIENT client;
    int idleMs = 0;
    int alarmed = 0;
    int delayFailed = 0;
    char lineBuf[BP_MAX_LINE + 2];
    char chunk[512];
    char answer[BP_MAX_OUT];

    memset(&client, 0, sizeof(client));
    client.fd = -1;
    bpSessionInit(&g_session, cfg);
    bpLog(BP_LOG_INFO, "server task started, port %u", (unsigned)cfg->port);

    while (!g_stop) {
        fd_set rfds;
        struct timeval tv;
        int width, n, k;

        if (listenFd < 0) {
            listenFd = openListener(cfg);
            if (listenFd < 0) {
                if (!alarmed) {
                    bpAlarm(BP_ALM_SERVER, "BINPICK listen failed", 1);
                    alarmed = 1;
                }
                bpSessionPoll(&g_session);
                delayMs(200, &delayFailed);
                continue;
            }
            bpLog(BP_LOG_INFO, "listening");
        }

        FD_ZERO(&rfds);
        FD_SET(listenFd, &rfds);
        width = listenFd + 1;
        if (client.fd >= 0) {
            FD_SET(client.fd, &rfds);
            if (client.fd + 1 > width)
                width = client.fd + 1;
        }
        tv.tv_sec = 0;
        tv.tv_usec = (long)cfg->pollMs * 1000L;
        n = mpSelect(width, &rfds, NULL, NULL, &tv);
        if (n < 0) {
            bpLog(BP_LOG_ERROR, "mpSelect failed");
            delayMs(cfg->pollMs, &delayFailed);
        } else if (n == 0) {
            idleMs += cfg->pollMs;
            client.silentMs += cfg->pollMs;
            client.connectedMs += cfg->pollMs;
        }

        if (n > 0 && FD_ISSET(listenFd, &rfds)) {
            struct sockaddr_in peer;
            int peerLen = (int)sizeof(peer);
            int fd = mpAccept(listenFd, (struct sockaddr *)&peer, &peerLen);
            if (fd < 0) {
                bpLog(BP_LOG_ERROR, "mpAccept failed");
            } else if (client.fd >= 0) {
                /* the served PC keeps the controller until it closes or falls silent */
                refuse(&client, fd);
            } else {
                int one = 1;
                client.fd = fd;
                if (mpSetsockopt(client.fd, IPPROTO_TCP, TCP_NODELAY, (char *)&one,
                                 (int)sizeof(one)) != OK)
                    bpLog(BP_LOG_ERROR, "TCP_NODELAY failed (continuing)");
                bpLog(BP_LOG_INFO, "PC connected");
                k = bpSessionConnect(&g_session, answer, (int)sizeof(answer));
                if (sendAll(client.fd, answer, k) != OK)
                    closeClient(&client, "send failed");
                idleMs = 0;
            }
        }

        if (n > 0 && client.fd >= 0 && FD_ISSET(client.fd, &rfds)) {
            int got = mpRecv(client.fd, chunk, (int)sizeof(chunk), 0);
            if (got <= 0) {
                closeClient(&client, got == 0 ? "closed by the PC" : "recv failed");
            } else {
                client.silentMs = 0;
                (void)onBytes(&client, chunk, got, lineBuf, answer, &idleMs);
            }
        }

        bpSessionPoll(&g_session);

        /* events only to a signed-in PC: others must not take them away */
        if (client.fd >= 0 && bpSessionSignedIn(&g_session)) {
            const char *ev;
            while ((ev = bpSessionPeek(&g_session)) != NULL) {
                if (sendAll(client.fd, ev, (int)strlen(ev)) != OK) {
                    closeClient(&client, "send failed");
                    break; /* stays queued for the next connection */
                }
                bpSessionPop(&g_session);
                idleMs = 0;
            }
        }
        if (client.fd >= 0 && !bpSessionSignedIn(&g_session) &&
            client.connectedMs >= cfg->authTimeoutMs)
            closeClient(&client, "no HELLO in time");
        if (client.fd >= 0 && client.silentMs >= cfg->pcTimeoutMs)
            closeClient(&client, "PC silent");
        if (client.fd >= 0 && idleMs >= cfg->heartbeatMs) {
            static const char hb[] = "HEARTBEAT 0\n";
            if (sendAll(client.fd, hb, (int)sizeof(hb) - 1) != OK)
                closeClient(&client, "send failed");
            idleMs = 0;
        }
    }

    closeClient(&client, "server stops");
    if (listenFd >= 0 && mpClose(listenFd) != OK)
        bpLog(BP_LOG_ERROR, "mpClose(listener) failed");
    bpLog(BP_LOG_INFO, "server task ends");
    return 0;
}
