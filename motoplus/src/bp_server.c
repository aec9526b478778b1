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
        mpListen(fd, 1) != OK) {
        if (mpClose(fd) != OK)
            bpLog(BP_LOG_ERROR, "close of failed listener failed");
        return ERROR;
    }
    return fd;
}

static void closeClient(int *fd, int *lineLen, int *discarding)
{
    if (*fd >= 0) {
        if (mpClose(*fd) != OK)
            bpLog(BP_LOG_ERROR, "mpClose(client) failed");
        bpLog(BP_LOG_INFO, "PC connection closed");
    }
    *fd = -1;
    *lineLen = 0; /* a partial line of a closed connection is dropped, never executed */
    *discarding = 0;
}

int bpServerTask(void)
{
    const BP_CONFIG *cfg = &g_bpConfig;
    int listenFd = -1;
    int client = -1;
    int lineLen = 0;
    int discarding = 0;
    int idleMs = 0;
    int alarmed = 0;
    int delayFailed = 0;
    char lineBuf[BP_MAX_LINE + 2];
    char chunk[512];
    char answer[BP_MAX_OUT];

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
        if (client >= 0) {
            FD_SET(client, &rfds);
            if (client + 1 > width)
                width = client + 1;
        }
        tv.tv_sec = 0;
        tv.tv_usec = (long)cfg->pollMs * 1000L;
        n = mpSelect(width, &rfds, NULL, NULL, &tv);
        if (n < 0) {
            bpLog(BP_LOG_ERROR, "mpSelect failed");
            delayMs(cfg->pollMs, &delayFailed);
        } else if (n == 0) {
            idleMs += cfg->pollMs;
        }

        if (n > 0 && FD_ISSET(listenFd, &rfds)) {
            struct sockaddr_in peer;
            int peerLen = (int)sizeof(peer);
            int fd = mpAccept(listenFd, (struct sockaddr *)&peer, &peerLen);
            if (fd < 0) {
                bpLog(BP_LOG_ERROR, "mpAccept failed");
            } else {
                int one = 1;
                if (client >= 0) {
                    bpLog(BP_LOG_INFO, "new PC connection replaces the old one");
                    closeClient(&client, &lineLen, &discarding);
                }
                client = fd;
                if (mpSetsockopt(client, IPPROTO_TCP, TCP_NODELAY, (char *)&one,
                                 (int)sizeof(one)) != OK)
                    bpLog(BP_LOG_ERROR, "TCP_NODELAY failed (continuing)");
                bpLog(BP_LOG_INFO, "PC connected");
                k = bpSessionBanner(answer, (int)sizeof(answer));
                if (sendAll(client, answer, k) != OK)
                    closeClient(&client, &lineLen, &discarding);
                idleMs = 0;
            }
        }

        if (n > 0 && client >= 0 && FD_ISSET(client, &rfds)) {
            int got = mpRecv(client, chunk, (int)sizeof(chunk), 0);
            if (got <= 0) {
                closeClient(&client, &lineLen, &discarding);
            } else {
                for (k = 0; k < got && client >= 0; ++k) {
                    char c = chunk[k];
                    int alen = 0;
                    if (c == '\n') {
                        if (discarding)
                            alen = bpSessionTooLong(answer, (int)sizeof(answer));
                        else
                            alen = bpSessionHandleLine(&g_session, lineBuf, lineLen, answer,
                                                       (int)sizeof(answer));
                        lineLen = 0;
                        discarding = 0;
                        if (alen > 0) {
                            if (sendAll(client, answer, alen) != OK)
                                closeClient(&client, &lineLen, &discarding);
                            idleMs = 0;
                        }
                    } else if (!discarding) {
                        /* room for BP_MAX_LINE characters plus a CR */
                        if (lineLen < BP_MAX_LINE + 1)
                            lineBuf[lineLen++] = c;
                        else
                            discarding = 1;
                    }
                }
            }
        }

        bpSessionPoll(&g_session);

        if (client >= 0) {
            const char *ev;
            while ((ev = bpSessionPeek(&g_session)) != NULL) {
                if (sendAll(client, ev, (int)strlen(ev)) != OK) {
                    closeClient(&client, &lineLen, &discarding);
                    break; /* stays queued for the next connection */
                }
                bpSessionPop(&g_session);
                idleMs = 0;
            }
        }
        if (client >= 0 && idleMs >= cfg->heartbeatMs) {
            static const char hb[] = "HEARTBEAT 0\n";
            if (sendAll(client, hb, (int)sizeof(hb) - 1) != OK)
                closeClient(&client, &lineLen, &discarding);
            idleMs = 0;
        }
    }

    closeClient(&client, &lineLen, &discarding);
    if (listenFd >= 0 && mpClose(listenFd) != OK)
        bpLog(BP_LOG_ERROR, "mpClose(listener) failed");
    bpLog(BP_LOG_INFO, "server task ends");
    return 0;
}
