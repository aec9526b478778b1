/**
 * mpMain.c - MotoPlus entry point: mpUsrRoot creates the server task and returns
 * (docs/yaskawa.md "Tasks and time": mpUsrRoot creates the application's tasks with
 * mpCreateTask and returns through mpExitUsrRoot). A failed task creation raises an alarm
 * instead of going on silently.
 */
#include "motoPlus.h"
#include "bp_config.h"
#include "bp_server.h"
#include "bp_debug.h"

int g_bpServerTid = ERROR;

void mpUsrRoot(int arg1, int arg2, int arg3, int arg4, int arg5, int arg6, int arg7, int arg8,
               int arg9, int arg10)
{
    bpServerClearStop();
    g_bpServerTid = mpCreateTask(MP_PRI_TIME_NORMAL, MP_STACK_SIZE, (FUNCPTR)bpServerTask,
                                 arg1, arg2, arg3, arg4, arg5, arg6, arg7, arg8, arg9, arg10);
    if (g_bpServerTid == ERROR) {
        bpLog(BP_LOG_ERROR, "mpCreateTask(server) failed");
        bpAlarm(BP_ALM_SERVER, "BINPICK task create failed", 2);
    }
    mpExitUsrRoot;
}
