/** bp_debug.c - see bp_debug.h. Only vprintf/printf: both exist in the MotoPlus libc. */
#include <stdio.h>
#include <stdarg.h>
#include <string.h>
#include "motoPlus.h"
#include "bp_config.h"
#include "bp_debug.h"

void bpLog(int level, const char *fmt, ...)
{
    va_list ap;
    if (level > g_bpConfig.verbose)
        return;
    va_start(ap, fmt);
    printf("[binpick] ");
    vprintf(fmt, ap);
    printf("\n");
    fflush(stdout);
    va_end(ap);
}

void bpLogMatrix(int level, const char *title, const double m[12])
{
    int r;
    if (level > g_bpConfig.verbose)
        return;
    printf("[binpick] %s\n", title);
    for (r = 0; r < 3; ++r)
        printf("[binpick]   [%10.6f %10.6f %10.6f %12.3f]\n", m[4 * r], m[4 * r + 1],
               m[4 * r + 2], m[4 * r + 3]);
    fflush(stdout);
}

void bpAlarm(int code, const char *text, int sub)
{
    char msg[33];
    strncpy(msg, text, sizeof(msg) - 1);
    msg[sizeof(msg) - 1] = '\0';
    if (mpSetAlarm((short)code, msg, (UCHAR)sub) != OK)
        bpLog(BP_LOG_ERROR, "mpSetAlarm(%d) failed: %s", code, text);
    bpLog(BP_LOG_ERROR, "alarm %d.%d: %s", code, sub, text);
}
