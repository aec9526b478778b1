/**
 * bp_debug.h - debug output of the controller application (the pendant console / stdout) and
 * the alarms it raises.
 */
#ifndef BP_DEBUG_H
#define BP_DEBUG_H

#define BP_LOG_ERROR 0
#define BP_LOG_INFO 1
#define BP_LOG_TRACE 2

/** printf-style line, prefixed "[binpick] ", printed when level <= g_bpConfig.verbose. */
void bpLog(int level, const char *fmt, ...);

/** Print a matrix (thesis order, mm) as three rows, like the thesis' SendPose did. */
void bpLogMatrix(int level, const char *title, const double m[12]);

/**
 * Raise controller alarm `code` (BP_ALM_*, bp_config.h) with `sub` as its subcode and `text`
 * cut to 32 characters, and log it as an error. A failed mpSetAlarm is logged too (it cannot be
 * reported any other way); the caller goes on with its own error handling either way.
 */
void bpAlarm(int code, const char *text, int sub);

#endif
