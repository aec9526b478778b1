/**
 * mpMain.c - MotoPlus entry point: mpUsrRoot loads the configuration file (bp_config.h), creates
 * the server task and returns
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
    char err[200];
    bpServerClearStop();
    if (g_bpConfigFile != NULL) {
        bpConfigDefaults(&g_bpConfig);
        if (bpConfigLoad(&g_bpConfig, g_bpConfigFile, err, (int)sizeof(err)) != 0) {
            /* the defaults stay, without a secret: every HELLO is refused, nothing moves */
            bpLog(BP_LOG_ERROR, "%s: %s", g_bpConfigFile, err);
            bpAlarm(BP_ALM_SERVER, "BINPICK config file error", 5);
            g_bpConfig.secretLen = 0;
        }
    }
    g_bpServerTid = mpCreateTask(MP_PRI_TIME_NORMAL, MP_STACK_SIZE, (FUNCPTR)bpServerTask,
                                 arg1, arg2, arg3, arg4, arg5, arg6, arg7, arg8, arg9, arg10);
    if (g_bpServerTid == ERROR) {
        bpLog(BP_LOG_ERROR, "mpCreateTask(server) failed");
        bpAlarm(BP_ALM_SERVER, "BINPICK task create failed", 2);
    }
    mpExitUsrRoot;
}
