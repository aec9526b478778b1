/**
 * mp_host.h - control and inspection of the host build of the MotoPlus API (motoplus/host/).
 *
 * The host shim keeps the controller's state in memory: B, I, D, R, P variables, the I/O table,
 * an alarm list and the status bits HSES reports. The simulator's job runner and the tests drive
 * and inspect that state through this C API; every function is thread-safe (one mutex).
 * None of this exists on a real controller.
 */
#ifndef BINPICK_HOST_MP_HOST_H
#define BINPICK_HOST_MP_HOST_H

#include "motoPlus.h"

#ifdef __cplusplus
extern "C" {
#endif

#define MP_HOST_NUM_B 1000
#define MP_HOST_NUM_I 1000
#define MP_HOST_NUM_D 1000
#define MP_HOST_NUM_R 1000
#define MP_HOST_NUM_P 1000
#define MP_HOST_NUM_IO 100000
#define MP_HOST_MAX_ALARMS 16
#define MP_HOST_MAX_TASKS 16

typedef struct {
    short code;
    unsigned char subcode;
    char text[33];
    unsigned long serial; /**< increases with every alarm raised since reset */
} MP_HOST_ALARM;

/** Clear every variable, I/O, alarm and injected fault. Call only with no tasks running. */
void mpHostReset(void);

int mpHostGetB(int n, int *value);
int mpHostSetB(int n, int value);
int mpHostGetI(int n, int *value);
int mpHostSetI(int n, int value);
int mpHostGetD(int n, long *value);
int mpHostSetD(int n, long value);
int mpHostGetR(int n, float *value);
int mpHostSetR(int n, float value);
int mpHostGetP(int n, MP_P_VAR_BUFF *p);
int mpHostSetP(int n, const MP_P_VAR_BUFF *p);
/** Writes to P variable n (any value). */
unsigned long mpHostPWriteCount(int n);

/** One bit of the I/O table by logical address (e.g. 10010 = universal output #1). */
int mpHostGetIO(unsigned long addr);
int mpHostSetIO(unsigned long addr, int value);

/** Alarms: newest first (index 0 = latest). Returns the number of active alarms. */
int mpHostAlarmCount(void);
int mpHostGetAlarm(int index, MP_HOST_ALARM *out);
void mpHostClearAlarms(void);

/** Status bits reported by HSES 0x72 and the simulator. */
void mpHostSetRunning(int running);
int mpHostGetRunning(void);
void mpHostSetServoOn(int on);
int mpHostGetServoOn(void);

/**
 * Fault injection: after `skip` matching calls succeed, the next `count` mpPutUserVars
 * (put != 0) or mpGetUserVars (put == 0) on var_type/var_no return ERROR without touching the
 * variable. var_no -1 matches any number.
 */
void mpHostInjectVarFault(int put, int var_type, int var_no, int skip, int count);

/** Port actually bound by the last mpBind (useful when binding port 0). */
int mpHostLastBoundPort(void);

/** Wait until every task created with mpCreateTask has returned (host only). */
void mpHostJoinTasks(void);

#ifdef __cplusplus
}
#endif

#endif
