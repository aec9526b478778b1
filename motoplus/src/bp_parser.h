/**
 * bp_parser.h - the line protocol codec (robot_link/PROTOCOL.md), pure: no I/O, no mp* calls,
 * no locale, no strtod. Lines are given with an explicit length so an embedded NUL is seen.
 */
#ifndef BP_PARSER_H
#define BP_PARSER_H

#include "bp_config.h"

/** Message types. */
#define BP_MSG_NONE 0
#define BP_MSG_HELLO 1
#define BP_MSG_PICK 2
#define BP_MSG_THESIS 3 /**< bare 12 comma-separated numbers -> P501 */
#define BP_MSG_STATUS 4
#define BP_MSG_HEARTBEAT 5
#define BP_MSG_JOURNAL 6 /**< JOURNAL seq pickseq: the fate of one PICK of this session */

/** Reasons; the text of each is what NAK carries (bpReasonText). */
#define BP_OK 0
#define BP_E_PARSE 1
#define BP_E_TOO_LONG 2
#define BP_E_NAN 3
#define BP_E_NOT_ORTHONORMAL 4
#define BP_E_WORKSPACE 5
#define BP_E_PVAR_WRITE 6
#define BP_E_BUSY 7
#define BP_E_VERSION 8
#define BP_E_REG_READ 9 /**< signal 10035: an R register (R000..R011) could not be read */
#define BP_E_AUTH 10    /**< not signed in (no valid HELLO), or a HELLO whose answer is wrong */
#define BP_E_IN_USE 11  /**< another PC holds the connection: this one is closed */

#define BP_MAX_SESSION 16
#define BP_MAC_HEX 64 /**< HELLO's answer: hex HMAC-SHA256, lower case */
#define BP_MAX_SEQ 999999999L

typedef struct {
    int type;          /**< BP_MSG_* */
    long seq;          /**< 0 when absent or unreadable */
    double m[12];      /**< nx ox ax px ny oy ay py nz oz az pz (rows of [R|p]), mm */
    int hasApproach;
    double approach;   /**< mm */
    int version;       /**< HELLO */
    char session[BP_MAX_SESSION + 1]; /**< HELLO, "" when absent */
    char mac[BP_MAC_HEX + 1];          /**< HELLO, "" when absent */
    long target;                       /**< JOURNAL: the PICK's seq */
} BP_MSG;

/**
 * Parse one line (without LF; one trailing CR is ignored). Returns BP_OK or BP_E_PARSE,
 * BP_E_TOO_LONG, BP_E_NAN. On error msg->seq holds the sequence number when it was readable,
 * so the answer can name it, and msg->type the keyword when it was recognised.
 */
int bpParseLine(const char *line, int len, BP_MSG *msg);

/**
 * Strict decimal number: [+-] digits [. digits] [(e|E) [+-] digits], or [+-] . digits ...
 * Returns BP_OK, BP_E_PARSE (anything else, including trailing garbage) or BP_E_NAN
 * (nan, inf, infinity in any case, or a value too large to be finite, e.g. 1e999).
 */
int bpParseNumber(const char *s, int len, double *out);

/** Strict sequence number: 1..9 decimal digits. Returns BP_OK or BP_E_PARSE. */
int bpParseSeq(const char *s, int len, long *out);

/** Lower-case reason text for NAK / FAILED ("parse", "nan", ...). */
const char *bpReasonText(int reason);

/**
 * Format `PICK seq <12 numbers> [approach]` + LF into out (cap >= BP_MAX_OUT). Rotation entries
 * with 9 decimals, positions and approach with 6. Returns the length, or -1 when a value is not
 * finite or |v| >= 1e6 (would not fit).
 */
int bpFormatPick(char *out, int cap, long seq, const double m[12], int hasApproach,
                 double approach);

/**
 * Format 12 matrix numbers separated by `sep` (' ' or ',') without LF. Returns the length or -1.
 * Needs cap >= BP_MAX_OUT.
 */
int bpFormatMatrix(char *out, int cap, const double m[12], char sep);

#endif
