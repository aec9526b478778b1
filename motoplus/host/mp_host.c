/**
 * mp_host.c - the used subset of the MotoPlus API on POSIX (C99 + pthreads).
 *
 * Sockets map 1:1 onto BSD sockets, tasks onto pthreads, variables and I/O onto an in-memory
 * table guarded by one mutex. The ZYX Euler functions use the units of docs/yaskawa.md ("Units
 * and the rotation convention"): X, Y, Z and the frame's p in micrometres, Rx, Ry, Rz in
 * 0.0001 deg, R = Rz(rz) * Ry(ry) * Rx(rx).
 */
#define _GNU_SOURCE
#include "mp_host.h"

#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <sched.h>
#include <time.h>
#include <unistd.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/** Milliseconds per tick on the host (a choice; code must use mpGetRtc(), not a constant). */
#define HOST_MS_PER_TICK 4

typedef struct {
    MP_P_VAR_BUFF p;
} HOST_PVAR;

typedef struct {
    int active;
    int put;
    int var_type;
    int var_no;
    int skip;
    int count;
} HOST_FAULT;

static pthread_mutex_t g_lock = PTHREAD_MUTEX_INITIALIZER;
static unsigned char g_b[MP_HOST_NUM_B];
static short g_i[MP_HOST_NUM_I];
static long g_d[MP_HOST_NUM_D];
static float g_r[MP_HOST_NUM_R];
static HOST_PVAR g_p[MP_HOST_NUM_P];
static unsigned long g_pwrites[MP_HOST_NUM_P];
static unsigned char g_io[MP_HOST_NUM_IO];
static MP_HOST_ALARM g_alarms[MP_HOST_MAX_ALARMS];
static int g_alarm_count;
static unsigned long g_alarm_serial;
static int g_running;
static int g_servo_on = 1;
static HOST_FAULT g_faults[8];
static int g_last_port;

/* ---------------------------------------------------------------- tasks */

typedef struct {
    pthread_t thread;
    int used;
    int joined;
    FUNCPTR entry;
    int args[10];
} HOST_TASK;

static HOST_TASK g_tasks[MP_HOST_MAX_TASKS];
static pthread_mutex_t g_task_lock = PTHREAD_MUTEX_INITIALIZER;

static void *task_trampoline(void *arg)
{
    HOST_TASK *t = (HOST_TASK *)arg;
    /* FUNCPTR is unprototyped, as on VxWorks: the entry receives up to ten int arguments. */
    t->entry(t->args[0], t->args[1], t->args[2], t->args[3], t->args[4], t->args[5], t->args[6],
             t->args[7], t->args[8], t->args[9]);
    return NULL;
}

int mpCreateTask(int priority, int stackSize, FUNCPTR entry, int arg1, int arg2, int arg3,
                 int arg4, int arg5, int arg6, int arg7, int arg8, int arg9, int arg10)
{
    int i;
    (void)priority;
    (void)stackSize;
    if (entry == NULL)
        return ERROR;
    pthread_mutex_lock(&g_task_lock);
    for (i = 0; i < MP_HOST_MAX_TASKS; ++i) {
        if (!g_tasks[i].used || g_tasks[i].joined) {
            HOST_TASK *t = &g_tasks[i];
            t->used = 1;
            t->joined = 0;
            t->entry = entry;
            t->args[0] = arg1; t->args[1] = arg2; t->args[2] = arg3; t->args[3] = arg4;
            t->args[4] = arg5; t->args[5] = arg6; t->args[6] = arg7; t->args[7] = arg8;
            t->args[8] = arg9; t->args[9] = arg10;
            if (pthread_create(&t->thread, NULL, task_trampoline, t) != 0) {
                t->used = 0;
                pthread_mutex_unlock(&g_task_lock);
                return ERROR;
            }
            pthread_mutex_unlock(&g_task_lock);
            return i + 1;
        }
    }
    pthread_mutex_unlock(&g_task_lock);
    return ERROR;
}

STATUS mpDeleteTask(int tid)
{
    /* A pthread cannot be killed safely; application tasks end by returning. */
    (void)tid;
    return ERROR;
}

void mpHostJoinTasks(void)
{
    int i;
    for (i = 0; i < MP_HOST_MAX_TASKS; ++i) {
        pthread_t th;
        int join = 0;
        pthread_mutex_lock(&g_task_lock);
        if (g_tasks[i].used && !g_tasks[i].joined) {
            th = g_tasks[i].thread;
            join = 1;
        }
        pthread_mutex_unlock(&g_task_lock);
        if (join) {
            pthread_join(th, NULL);
            pthread_mutex_lock(&g_task_lock);
            g_tasks[i].joined = 1;
            pthread_mutex_unlock(&g_task_lock);
        }
    }
}

int mpGetRtc(void) { return HOST_MS_PER_TICK; }

STATUS mpTaskDelay(int ticks)
{
    struct timespec ts;
    long ms;
    if (ticks <= 0) {
        sched_yield();
        return OK;
    }
    ms = (long)ticks * HOST_MS_PER_TICK;
    ts.tv_sec = ms / 1000;
    ts.tv_nsec = (ms % 1000) * 1000000L;
    while (nanosleep(&ts, &ts) != 0 && errno == EINTR) {
    }
    return OK;
}

/* ---------------------------------------------------------------- semaphores */

typedef struct {
    pthread_mutex_t m;
    pthread_cond_t c;
    int full;
} HOST_SEM;

SEM_ID mpSemBCreate(int options, int initialState)
{
    HOST_SEM *s = (HOST_SEM *)calloc(1, sizeof(HOST_SEM));
    (void)options;
    if (s == NULL)
        return NULL;
    pthread_mutex_init(&s->m, NULL);
    pthread_cond_init(&s->c, NULL);
    s->full = initialState == SEM_FULL;
    return s;
}

STATUS mpSemTake(SEM_ID sem, int timeoutTicks)
{
    HOST_SEM *s = (HOST_SEM *)sem;
    struct timespec dl;
    if (s == NULL)
        return ERROR;
    pthread_mutex_lock(&s->m);
    if (timeoutTicks == WAIT_FOREVER) {
        while (!s->full)
            pthread_cond_wait(&s->c, &s->m);
    } else {
        long ms = (long)timeoutTicks * HOST_MS_PER_TICK;
        clock_gettime(CLOCK_REALTIME, &dl);
        dl.tv_sec += ms / 1000;
        dl.tv_nsec += (ms % 1000) * 1000000L;
        if (dl.tv_nsec >= 1000000000L) {
            dl.tv_sec += 1;
            dl.tv_nsec -= 1000000000L;
        }
        while (!s->full) {
            if (pthread_cond_timedwait(&s->c, &s->m, &dl) == ETIMEDOUT)
                break;
        }
        if (!s->full) {
            pthread_mutex_unlock(&s->m);
            return ERROR;
        }
    }
    s->full = 0;
    pthread_mutex_unlock(&s->m);
    return OK;
}

STATUS mpSemGive(SEM_ID sem)
{
    HOST_SEM *s = (HOST_SEM *)sem;
    if (s == NULL)
        return ERROR;
    pthread_mutex_lock(&s->m);
    s->full = 1;
    pthread_cond_signal(&s->c);
    pthread_mutex_unlock(&s->m);
    return OK;
}

STATUS mpSemDelete(SEM_ID sem)
{
    HOST_SEM *s = (HOST_SEM *)sem;
    if (s == NULL)
        return ERROR;
    pthread_mutex_destroy(&s->m);
    pthread_cond_destroy(&s->c);
    free(s);
    return OK;
}

/* ---------------------------------------------------------------- sockets */

int mpSocket(int domain, int type, int protocol) { return socket(domain, type, protocol); }

int mpBind(int s, struct sockaddr *name, int namelen)
{
    struct sockaddr_in sin;
    socklen_t len = sizeof(sin);
    int rc = bind(s, name, (socklen_t)namelen);
    if (rc == 0 && getsockname(s, (struct sockaddr *)&sin, &len) == 0) {
        pthread_mutex_lock(&g_lock);
        g_last_port = ntohs(sin.sin_port);
        pthread_mutex_unlock(&g_lock);
    }
    return rc == 0 ? OK : ERROR;
}

int mpListen(int s, int backlog) { return listen(s, backlog) == 0 ? OK : ERROR; }

int mpAccept(int s, struct sockaddr *addr, int *addrlen)
{
    socklen_t len = addrlen ? (socklen_t)*addrlen : 0;
    int fd = accept(s, addr, addrlen ? &len : NULL);
    if (fd >= 0 && addrlen)
        *addrlen = (int)len;
    return fd;
}

int mpConnect(int s, struct sockaddr *name, int namelen)
{
    return connect(s, name, (socklen_t)namelen) == 0 ? OK : ERROR;
}

int mpRecv(int s, char *buf, int bufLen, int flags)
{
    ssize_t n;
    do {
        n = recv(s, buf, (size_t)bufLen, flags);
    } while (n < 0 && errno == EINTR);
    return (int)n;
}

int mpSend(int s, const char *buf, int bufLen, int flags)
{
    ssize_t n;
    do {
        n = send(s, buf, (size_t)bufLen, flags | MSG_NOSIGNAL);
    } while (n < 0 && errno == EINTR);
    return (int)n;
}

STATUS mpClose(int fd) { return close(fd) == 0 ? OK : ERROR; }

int mpSelect(int width, fd_set *r, fd_set *w, fd_set *e, struct timeval *tv)
{
    return select(width, r, w, e, tv);
}

int mpSetsockopt(int s, int level, int optname, char *optval, int optlen)
{
    return setsockopt(s, level, optname, optval, (socklen_t)optlen) == 0 ? OK : ERROR;
}

unsigned short mpHtons(unsigned short v) { return htons(v); }
unsigned long mpHtonl(unsigned long v) { return htonl((uint32_t)v); }

int mpHostLastBoundPort(void)
{
    int p;
    pthread_mutex_lock(&g_lock);
    p = g_last_port;
    pthread_mutex_unlock(&g_lock);
    return p;
}

/* ---------------------------------------------------------------- I/O */

static int io_writable(unsigned long addr)
{
    /* docs/yaskawa.md "Universal I/O": general outputs 10010-11287, network inputs 25010-26287. */
    return (addr >= 10010 && addr <= 11287) || (addr >= 25010 && addr <= 26287);
}

LONG mpReadIO(MP_IO_INFO *addrs, USHORT *values, LONG num)
{
    LONG k;
    if (addrs == NULL || values == NULL || num <= 0)
        return ERROR;
    pthread_mutex_lock(&g_lock);
    for (k = 0; k < num; ++k) {
        if (addrs[k].ulAddr >= MP_HOST_NUM_IO || addrs[k].ulAddr % 10 > 7) {
            pthread_mutex_unlock(&g_lock);
            return ERROR;
        }
    }
    for (k = 0; k < num; ++k)
        values[k] = g_io[addrs[k].ulAddr];
    pthread_mutex_unlock(&g_lock);
    return OK;
}

LONG mpWriteIO(MP_IO_DATA *data, LONG num)
{
    LONG k;
    if (data == NULL || num <= 0)
        return ERROR;
    pthread_mutex_lock(&g_lock);
    for (k = 0; k < num; ++k) {
        if (!io_writable(data[k].ulAddr) || data[k].ulAddr % 10 > 7) {
            pthread_mutex_unlock(&g_lock);
            return ERROR;
        }
    }
    for (k = 0; k < num; ++k)
        g_io[data[k].ulAddr] = data[k].ulValue ? 1 : 0;
    pthread_mutex_unlock(&g_lock);
    return OK;
}

int mpHostGetIO(unsigned long addr)
{
    int v;
    if (addr >= MP_HOST_NUM_IO)
        return -1;
    pthread_mutex_lock(&g_lock);
    v = g_io[addr];
    pthread_mutex_unlock(&g_lock);
    return v;
}

int mpHostSetIO(unsigned long addr, int value)
{
    if (addr >= MP_HOST_NUM_IO || addr % 10 > 7)
        return -1;
    pthread_mutex_lock(&g_lock);
    g_io[addr] = value ? 1 : 0;
    pthread_mutex_unlock(&g_lock);
    return 0;
}

/* ---------------------------------------------------------------- variables */

/** Called with g_lock held. Returns 1 when an injected fault consumes this call. */
static int take_fault(int put, int var_type, int var_no)
{
    int k;
    for (k = 0; k < (int)(sizeof(g_faults) / sizeof(g_faults[0])); ++k) {
        HOST_FAULT *f = &g_faults[k];
        if (f->active && f->put == put && f->var_type == var_type &&
            (f->var_no < 0 || f->var_no == var_no)) {
            if (f->skip > 0) {
                f->skip--;
                return 0;
            }
            if (--f->count <= 0)
                f->active = 0;
            return 1;
        }
    }
    return 0;
}

void mpHostInjectVarFault(int put, int var_type, int var_no, int skip, int count)
{
    int k;
    pthread_mutex_lock(&g_lock);
    for (k = 0; k < (int)(sizeof(g_faults) / sizeof(g_faults[0])); ++k) {
        if (!g_faults[k].active) {
            g_faults[k].active = count > 0;
            g_faults[k].put = put ? 1 : 0;
            g_faults[k].var_type = var_type;
            g_faults[k].var_no = var_no;
            g_faults[k].skip = skip;
            g_faults[k].count = count;
            break;
        }
    }
    pthread_mutex_unlock(&g_lock);
}

static int var_limit(int type)
{
    switch (type) {
    case MP_VAR_B: return MP_HOST_NUM_B;
    case MP_VAR_I: return MP_HOST_NUM_I;
    case MP_VAR_D: return MP_HOST_NUM_D;
    case MP_VAR_R: return MP_HOST_NUM_R;
    case MP_VAR_P: return MP_HOST_NUM_P;
    default: return 0;
    }
}

LONG mpGetUserVars(MP_USR_VAR_INFO *info)
{
    if (info == NULL || info->var_no < 0 || info->var_no >= var_limit(info->var_type))
        return ERROR;
    pthread_mutex_lock(&g_lock);
    if (take_fault(0, info->var_type, info->var_no)) {
        pthread_mutex_unlock(&g_lock);
        return ERROR;
    }
    switch (info->var_type) {
    case MP_VAR_B: info->val.b = g_b[info->var_no]; break;
    case MP_VAR_I: info->val.i = g_i[info->var_no]; break;
    case MP_VAR_D: info->val.d = g_d[info->var_no]; break;
    case MP_VAR_R: info->val.r = g_r[info->var_no]; break;
    case MP_VAR_P: info->val.p = g_p[info->var_no].p; break;
    default: break;
    }
    pthread_mutex_unlock(&g_lock);
    return OK;
}

LONG mpPutUserVars(MP_USR_VAR_INFO *info)
{
    if (info == NULL || info->var_no < 0 || info->var_no >= var_limit(info->var_type))
        return ERROR;
    pthread_mutex_lock(&g_lock);
    if (take_fault(1, info->var_type, info->var_no)) {
        pthread_mutex_unlock(&g_lock);
        return ERROR;
    }
    switch (info->var_type) {
    case MP_VAR_B: g_b[info->var_no] = info->val.b; break;
    case MP_VAR_I: g_i[info->var_no] = info->val.i; break;
    case MP_VAR_D: g_d[info->var_no] = info->val.d; break;
    case MP_VAR_R: g_r[info->var_no] = info->val.r; break;
    case MP_VAR_P:
        g_p[info->var_no].p = info->val.p;
        g_pwrites[info->var_no]++;
        break;
    default: break;
    }
    pthread_mutex_unlock(&g_lock);
    return OK;
}

#define HOST_GETSET(NAME, ARR, LIM, T)                                     \
    int mpHostGet##NAME(int n, T *value)                                   \
    {                                                                      \
        if (n < 0 || n >= LIM || value == NULL)                            \
            return -1;                                                     \
        pthread_mutex_lock(&g_lock);                                       \
        *value = (T)ARR[n];                                                \
        pthread_mutex_unlock(&g_lock);                                     \
        return 0;                                                          \
    }                                                                      \
    int mpHostSet##NAME(int n, T value)                                    \
    {                                                                      \
        if (n < 0 || n >= LIM)                                             \
            return -1;                                                     \
        pthread_mutex_lock(&g_lock);                                       \
        ARR[n] = value;                                                    \
        pthread_mutex_unlock(&g_lock);                                     \
        return 0;                                                          \
    }

HOST_GETSET(B, g_b, MP_HOST_NUM_B, int)
HOST_GETSET(I, g_i, MP_HOST_NUM_I, int)
HOST_GETSET(R, g_r, MP_HOST_NUM_R, float)
HOST_GETSET(D, g_d, MP_HOST_NUM_D, long)

int mpHostGetP(int n, MP_P_VAR_BUFF *p)
{
    if (n < 0 || n >= MP_HOST_NUM_P || p == NULL)
        return -1;
    pthread_mutex_lock(&g_lock);
    *p = g_p[n].p;
    pthread_mutex_unlock(&g_lock);
    return 0;
}

int mpHostSetP(int n, const MP_P_VAR_BUFF *p)
{
    if (n < 0 || n >= MP_HOST_NUM_P || p == NULL)
        return -1;
    pthread_mutex_lock(&g_lock);
    g_p[n].p = *p;
    g_pwrites[n]++;
    pthread_mutex_unlock(&g_lock);
    return 0;
}

unsigned long mpHostPWriteCount(int n)
{
    unsigned long c;
    if (n < 0 || n >= MP_HOST_NUM_P)
        return 0;
    pthread_mutex_lock(&g_lock);
    c = g_pwrites[n];
    pthread_mutex_unlock(&g_lock);
    return c;
}

/* ---------------------------------------------------------------- alarms, status */

int mpSetAlarm(short alm_code, char *alm_msg, UCHAR sub_code)
{
    int k;
    pthread_mutex_lock(&g_lock);
    if (g_alarm_count < MP_HOST_MAX_ALARMS)
        g_alarm_count++;
    for (k = g_alarm_count - 1; k > 0; --k)
        g_alarms[k] = g_alarms[k - 1];
    memset(&g_alarms[0], 0, sizeof(g_alarms[0]));
    g_alarms[0].code = alm_code;
    g_alarms[0].subcode = sub_code;
    if (alm_msg)
        strncpy(g_alarms[0].text, alm_msg, sizeof(g_alarms[0].text) - 1);
    g_alarms[0].serial = ++g_alarm_serial;
    pthread_mutex_unlock(&g_lock);
    fprintf(stderr, "[mp_host] ALARM %d.%u %s\n", (int)alm_code, (unsigned)sub_code,
            alm_msg ? alm_msg : "");
    return OK;
}

int mpHostAlarmCount(void)
{
    int n;
    pthread_mutex_lock(&g_lock);
    n = g_alarm_count;
    pthread_mutex_unlock(&g_lock);
    return n;
}

int mpHostGetAlarm(int index, MP_HOST_ALARM *out)
{
    int rc = -1;
    pthread_mutex_lock(&g_lock);
    if (out && index >= 0 && index < g_alarm_count) {
        *out = g_alarms[index];
        rc = 0;
    }
    pthread_mutex_unlock(&g_lock);
    return rc;
}

void mpHostClearAlarms(void)
{
    pthread_mutex_lock(&g_lock);
    g_alarm_count = 0;
    pthread_mutex_unlock(&g_lock);
}

void mpHostSetRunning(int running)
{
    pthread_mutex_lock(&g_lock);
    g_running = running ? 1 : 0;
    pthread_mutex_unlock(&g_lock);
}

int mpHostGetRunning(void)
{
    int v;
    pthread_mutex_lock(&g_lock);
    v = g_running;
    pthread_mutex_unlock(&g_lock);
    return v;
}

void mpHostSetServoOn(int on)
{
    pthread_mutex_lock(&g_lock);
    g_servo_on = on ? 1 : 0;
    pthread_mutex_unlock(&g_lock);
}

int mpHostGetServoOn(void)
{
    int v;
    pthread_mutex_lock(&g_lock);
    v = g_servo_on;
    pthread_mutex_unlock(&g_lock);
    return v;
}

void mpHostReset(void)
{
    pthread_mutex_lock(&g_lock);
    memset(g_b, 0, sizeof(g_b));
    memset(g_i, 0, sizeof(g_i));
    memset(g_d, 0, sizeof(g_d));
    memset(g_r, 0, sizeof(g_r));
    memset(g_p, 0, sizeof(g_p));
    memset(g_pwrites, 0, sizeof(g_pwrites));
    memset(g_io, 0, sizeof(g_io));
    memset(g_faults, 0, sizeof(g_faults));
    g_alarm_count = 0;
    g_running = 0;
    g_servo_on = 1;
    pthread_mutex_unlock(&g_lock);
}

/* ---------------------------------------------------------------- ZYX Euler */

static int to_long(double v, long *out)
{
    if (!(v > -2147483647.0 && v < 2147483647.0)) /* also false for NaN */
        return -1;
    *out = (long)(v < 0 ? v - 0.5 : v + 0.5);
    return 0;
}

int mpZYXeulerToFrame(MP_COORD *coord, MP_FRAME *frame)
{
    double rx, ry, rz, cx, sx, cy, sy, cz, sz;
    if (coord == NULL || frame == NULL)
        return ERROR;
    rx = coord->rx * 1e-4 * M_PI / 180.0;
    ry = coord->ry * 1e-4 * M_PI / 180.0;
    rz = coord->rz * 1e-4 * M_PI / 180.0;
    cx = cos(rx); sx = sin(rx);
    cy = cos(ry); sy = sin(ry);
    cz = cos(rz); sz = sin(rz);
    /* R = Rz * Ry * Rx; n, o, a are its columns. */
    frame->nx = cz * cy;
    frame->ny = sz * cy;
    frame->nz = -sy;
    frame->ox = cz * sy * sx - sz * cx;
    frame->oy = sz * sy * sx + cz * cx;
    frame->oz = cy * sx;
    frame->ax = cz * sy * cx + sz * sx;
    frame->ay = sz * sy * cx - cz * sx;
    frame->az = cy * cx;
    frame->px = (double)coord->x;
    frame->py = (double)coord->y;
    frame->pz = (double)coord->z;
    return OK;
}

int mpFrameToZYXeuler(MP_FRAME *frame, MP_COORD *coord)
{
    double rx, ry, rz, cy;
    const double k = 180.0 / M_PI * 1e4;
    MP_COORD c;
    if (frame == NULL || coord == NULL)
        return ERROR;
    cy = sqrt(frame->nx * frame->nx + frame->ny * frame->ny);
    ry = atan2(-frame->nz, cy);
    /* The PC side's rule (core/pose.cpp, rotationToZyx): below 1e-7 of cos(ry), less than the
     * 0.0001 deg resolution, only rz - rx (ry = +90) or rz + rx (ry = -90) is defined; rx = 0
     * and rz carries the rotation, from ox = -sin rz and oy = cos rz. */
    if (cy >= 1e-7) {
        rz = atan2(frame->ny, frame->nx);
        rx = atan2(frame->oz, frame->az);
    } else {
        rx = 0.0;
        rz = atan2(-frame->ox, frame->oy);
    }
    memset(&c, 0, sizeof(c));
    if (to_long(frame->px, &c.x) || to_long(frame->py, &c.y) || to_long(frame->pz, &c.z) ||
        to_long(rx * k, &c.rx) || to_long(ry * k, &c.ry) || to_long(rz * k, &c.rz))
        return ERROR;
    c.ex1 = coord->ex1;
    c.ex2 = coord->ex2;
    *coord = c;
    return OK;
}
