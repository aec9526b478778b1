/**
 * motoPlus.h (host stand-in) - the subset of the MotoPlus SDK API that binpick's controller
 * application uses, implemented on POSIX by motoplus/host/mp_host.c.
 *
 * Yaskawa's real header is not public. Names and signatures follow what public code agrees on
 * (docs/yaskawa.md, "MotoPlus C API": MotoROS1 mpMain.c/Controller.c/IoServer.c, the NIST stand-in
 * motoPlus.h of harmanpa/crcl, Yaskawa's UserVariableAccess sample). Numeric values of enums
 * (MP_VAR_*, MP_*_DTYPE) are this file's choice: application code uses the names only, never
 * the numbers or the byte layout of a buffer (docs/yaskawa.md: "code against field names").
 *
 * Written to compile under -std=c89 -pedantic so the application sources that include it prove
 * their C89 compatibility on the host.
 */
#ifndef BINPICK_HOST_MOTOPLUS_H
#define BINPICK_HOST_MOTOPLUS_H

#include <stdio.h>
#include <string.h>
#include <stdlib.h>
#include <sys/types.h>
#include <sys/time.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <arpa/inet.h>

#ifdef __cplusplus
extern "C" {
#endif

/** VxWorks basic types as used by MotoPlus code. */
typedef int STATUS;
typedef int BOOL;
typedef long LONG;
typedef unsigned long ULONG;
typedef short SHORT;
typedef unsigned short USHORT;
typedef char CHAR;
typedef unsigned char UCHAR;
typedef int INT32;
typedef unsigned int UINT32;
typedef unsigned short UINT16;

#ifndef OK
#define OK 0
#endif
#ifndef ERROR
#define ERROR (-1)
#endif
#ifndef TRUE
#define TRUE 1
#endif
#ifndef FALSE
#define FALSE 0
#endif

#define NO_WAIT (0)
#define WAIT_FOREVER (-1)

/** Task creation (docs/yaskawa.md "Tasks and time": mpCreateTask returns ERROR on failure). */
#ifdef __cplusplus
typedef int (*FUNCPTR)(...);
#else
typedef int (*FUNCPTR)();
#endif
#define MP_PRI_TIME_NORMAL 3
#define MP_PRI_TIME_CRITICAL 1
#define MP_STACK_SIZE (64 * 1024)

int mpCreateTask(int priority, int stackSize, FUNCPTR entry, int arg1, int arg2, int arg3,
                 int arg4, int arg5, int arg6, int arg7, int arg8, int arg9, int arg10);
STATUS mpDeleteTask(int tid);
STATUS mpTaskDelay(int ticks);
/** Milliseconds per tick (docs/yaskawa.md "Tasks and time": ticks = ms / mpGetRtc()). */
int mpGetRtc(void);

/** Semaphores (VxWorks binary semaphores as MotoROS uses them). */
typedef void *SEM_ID;
#define SEM_Q_FIFO 0
#define SEM_EMPTY 0
#define SEM_FULL 1
SEM_ID mpSemBCreate(int options, int initialState);
STATUS mpSemTake(SEM_ID sem, int timeoutTicks);
STATUS mpSemGive(SEM_ID sem);
STATUS mpSemDelete(SEM_ID sem);

/** Sockets (docs/yaskawa.md: mpRecv <= 0 means the peer closed or an error). */
int mpSocket(int domain, int type, int protocol);
int mpBind(int s, struct sockaddr *name, int namelen);
int mpListen(int s, int backlog);
int mpAccept(int s, struct sockaddr *addr, int *addrlen);
int mpConnect(int s, struct sockaddr *name, int namelen);
int mpRecv(int s, char *buf, int bufLen, int flags);
int mpSend(int s, const char *buf, int bufLen, int flags);
STATUS mpClose(int fd);
int mpSelect(int width, fd_set *r, fd_set *w, fd_set *e, struct timeval *tv);
int mpSetsockopt(int s, int level, int optname, char *optval, int optlen);
unsigned short mpHtons(unsigned short v);
unsigned long mpHtonl(unsigned long v);

/** I/O (docs/yaskawa.md "Universal I/O": outputs 10010-11287, network inputs 25010-26287). */
typedef struct { ULONG ulAddr; } MP_IO_INFO;
typedef struct { ULONG ulAddr; ULONG ulValue; } MP_IO_DATA;
LONG mpReadIO(MP_IO_INFO *addrs, USHORT *values, LONG num);
LONG mpWriteIO(MP_IO_DATA *data, LONG num);

/**
 * Cartesian coordinates and frames (docs/yaskawa.md "Units and the rotation convention": um and
 * 0.0001 deg, R = Rz*Ry*Rx).
 */
typedef struct { long x, y, z; long rx, ry, rz; long ex1, ex2; } MP_COORD;
typedef struct { double nx, ny, nz, ox, oy, oz, ax, ay, az, px, py, pz; } MP_FRAME;
int mpZYXeulerToFrame(MP_COORD *coord, MP_FRAME *frame);
int mpFrameToZYXeuler(MP_FRAME *frame, MP_COORD *coord);

/** User variables (docs/yaskawa.md: MP_USR_VAR_INFO with var_type, var_no and a union val). */
#define MP_VAR_B 0
#define MP_VAR_I 1
#define MP_VAR_D 2
#define MP_VAR_R 3
#define MP_VAR_S 4
#define MP_VAR_P 5

#define MP_PULSE_DTYPE 0
#define MP_BASE_DTYPE 16
#define MP_ROBO_DTYPE 17
#define MP_USER_DTYPE 18

#define MP_GRP_AXES_NUM 8
#define STR_VAR_SIZE 17

typedef UCHAR MP_B_VAR_BUFF;
typedef SHORT MP_I_VAR_BUFF;
typedef LONG MP_D_VAR_BUFF;
typedef float MP_R_VAR_BUFF;

typedef struct {
    int dtype;                    /**< MP_PULSE_DTYPE, MP_BASE_DTYPE, MP_ROBO_DTYPE, MP_USER_DTYPE */
    int uf_no;                    /**< user frame number */
    int tool_no;                  /**< tool number */
    int fig_ctrl;                 /**< figure (configuration) bits */
    long data[MP_GRP_AXES_NUM];   /**< X Y Z [um], Rx Ry Rz [0.0001 deg], Re, external */
} MP_P_VAR_BUFF;

typedef struct {
    int var_type;
    int var_no;
    union {
        MP_B_VAR_BUFF b;
        MP_I_VAR_BUFF i;
        MP_D_VAR_BUFF d;
        MP_R_VAR_BUFF r;
        char s[STR_VAR_SIZE];
        MP_P_VAR_BUFF p;
    } val;
} MP_USR_VAR_INFO;

LONG mpGetUserVars(MP_USR_VAR_INFO *info);
LONG mpPutUserVars(MP_USR_VAR_INFO *info);

/** End of mpUsrRoot (a statement macro in the SDK; nothing to do on the host). */
#define mpExitUsrRoot ((void)0)
void mpUsrRoot(int arg1, int arg2, int arg3, int arg4, int arg5, int arg6, int arg7, int arg8,
               int arg9, int arg10);

/** Alarms (docs/yaskawa.md "Alarms": MotoROS raises mpSetAlarm(8000+n, "text", subcode)). */
int mpSetAlarm(short alm_code, char *alm_msg, UCHAR sub_code);

#ifdef __cplusplus
}
#endif

#endif
