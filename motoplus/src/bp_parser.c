/**
 * bp_parser.c - strict, locale-free parsing of the line protocol (robot_link/PROTOCOL.md).
 *
 * Numbers are parsed by hand instead of strtod: strtod follows the locale's decimal point,
 * accepts "nan", "inf", hex floats and leading white space, and the MotoPlus libc's behaviour
 * on overflow is not documented. Digits are accumulated exactly (up to 17 significant) and
 * scaled by exact powers of ten, which rounds correctly for the short numbers a PC sends.
 */
#include <stdio.h>
#include <string.h>
#include "bp_parser.h"

static const double kPow10[23] = {
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11,
    1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22
};

static int isDigit(char c) { return c >= '0' && c <= '9'; }
static int isBlank(char c) { return c == ' ' || c == '\t'; }

static char lowerAscii(char c)
{
    return (c >= 'A' && c <= 'Z') ? (char)(c - 'A' + 'a') : c;
}

/** 1 when s[0..len) starts with the lower-case word w, ignoring case. */
static int startsWithWord(const char *s, int len, const char *w)
{
    int k;
    int wl = (int)strlen(w);
    if (len < wl)
        return 0;
    for (k = 0; k < wl; ++k) {
        if (lowerAscii(s[k]) != w[k])
            return 0;
    }
    return 1;
}

int bpParseNumber(const char *s, int len, double *out)
{
    int i = 0;
    int neg = 0;
    int sawDigit = 0;
    int sigDigits = 0;
    long exp10 = 0;
    long ev = 0;
    int eneg = 0;
    double mant = 0.0;
    double v;
    long e;

    if (s == NULL || out == NULL || len <= 0)
        return BP_E_PARSE;
    if (s[i] == '+' || s[i] == '-') {
        neg = s[i] == '-';
        ++i;
    }
    if (startsWithWord(s + i, len - i, "nan") || startsWithWord(s + i, len - i, "inf"))
        return BP_E_NAN;
    while (i < len && isDigit(s[i])) {
        int d = s[i] - '0';
        sawDigit = 1;
        if (sigDigits < 17) {
            mant = mant * 10.0 + d;
            if (mant != 0.0)
                ++sigDigits;
        } else {
            ++exp10;
        }
        ++i;
    }
    if (i < len && s[i] == '.') {
        ++i;
        while (i < len && isDigit(s[i])) {
            int d = s[i] - '0';
            sawDigit = 1;
            if (sigDigits < 17) {
                mant = mant * 10.0 + d;
                --exp10;
                if (mant != 0.0)
                    ++sigDigits;
            }
            ++i;
        }
    }
    if (!sawDigit)
        return BP_E_PARSE;
    if (i < len && (s[i] == 'e' || s[i] == 'E')) {
        int expDigits = 0;
        ++i;
        if (i < len && (s[i] == '+' || s[i] == '-')) {
            eneg = s[i] == '-';
            ++i;
        }
        while (i < len && isDigit(s[i])) {
            if (ev < 100000L)
                ev = ev * 10 + (s[i] - '0');
            ++expDigits;
            ++i;
        }
        if (expDigits == 0)
            return BP_E_PARSE;
    }
    if (i != len)
        return BP_E_PARSE; /* trailing garbage */

    if (mant == 0.0) {
        *out = 0.0;
        return BP_OK;
    }
    e = exp10 + (eneg ? -ev : ev);
    /* decimal order of magnitude of the value is sigDigits + e - 1 */
    if (sigDigits + e - 1 > 300)
        return BP_E_NAN; /* 1e999 and the like: not a finite value */
    if (sigDigits + e - 1 < -300) {
        *out = 0.0;
        return BP_OK;
    }
    v = mant;
    if (e > 0) {
        while (e > 22) {
            v *= 1e22;
            e -= 22;
        }
        v *= kPow10[e];
    } else if (e < 0) {
        while (e < -22) {
            v /= 1e22;
            e += 22;
        }
        v /= kPow10[-e];
    }
    *out = neg ? -v : v;
    return BP_OK;
}

int bpParseSeq(const char *s, int len, long *out)
{
    int k;
    long v = 0;
    if (s == NULL || out == NULL || len <= 0 || len > 9)
        return BP_E_PARSE;
    for (k = 0; k < len; ++k) {
        if (!isDigit(s[k]))
            return BP_E_PARSE;
        v = v * 10 + (s[k] - '0');
    }
    *out = v;
    return BP_OK;
}

const char *bpReasonText(int reason)
{
    switch (reason) {
    case BP_OK: return "ok";
    case BP_E_PARSE: return "parse";
    case BP_E_TOO_LONG: return "too_long";
    case BP_E_NAN: return "nan";
    case BP_E_NOT_ORTHONORMAL: return "not_orthonormal";
    case BP_E_WORKSPACE: return "workspace";
    case BP_E_PVAR_WRITE: return "pvar_write";
    case BP_E_BUSY: return "busy";
    case BP_E_VERSION: return "version";
    case BP_E_REG_READ: return "reg_read";
    case BP_E_AUTH: return "auth";
    case BP_E_IN_USE: return "in_use";
    default: return "internal";
    }
}

/** A token of a space-separated line. */
typedef struct {
    const char *p;
    int n;
} BP_TOK;

#define BP_MAX_TOKENS 16

/** Split on runs of SP/HT. Returns the count, or -1 when there are more than max tokens. */
static int tokenize(const char *s, int len, BP_TOK *tok, int max)
{
    int i = 0;
    int count = 0;
    while (i < len) {
        int start;
        while (i < len && isBlank(s[i]))
            ++i;
        if (i >= len)
            break;
        start = i;
        while (i < len && !isBlank(s[i]))
            ++i;
        if (count >= max)
            return -1;
        tok[count].p = s + start;
        tok[count].n = i - start;
        ++count;
    }
    return count;
}

static int tokEquals(const BP_TOK *t, const char *word)
{
    int wl = (int)strlen(word);
    return t->n == wl && memcmp(t->p, word, (size_t)wl) == 0;
}

/** Combine two error codes: NaN wins over a plain parse error (it names the actual problem). */
static int worse(int a, int b)
{
    if (a == BP_OK)
        return b;
    if (b == BP_OK)
        return a;
    return (a == BP_E_NAN || b == BP_E_NAN) ? BP_E_NAN : a;
}

static int parseThesis(const char *s, int len, BP_MSG *msg)
{
    int i = 0;
    int field = 0;
    int rc = BP_OK;
    msg->type = BP_MSG_THESIS;
    while (field < 12) {
        int start, end;
        double v = 0.0;
        while (i < len && isBlank(s[i]))
            ++i;
        start = i;
        while (i < len && s[i] != ',' && !isBlank(s[i]))
            ++i;
        end = i;
        while (i < len && isBlank(s[i]))
            ++i;
        if (end == start)
            return BP_E_PARSE; /* empty field: ",1,..", "1,,2", trailing "," */
        rc = worse(rc, bpParseNumber(s + start, end - start, &v));
        msg->m[field] = v;
        ++field;
        if (field < 12) {
            if (i >= len || s[i] != ',')
                return BP_E_PARSE; /* too few numbers or blanks inside a number */
            ++i;
        }
    }
    if (i != len)
        return BP_E_PARSE; /* a 13th field, a trailing comma or garbage */
    return rc;
}

static int validSessionChar(char c)
{
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || isDigit(c) || c == '_' ||
           c == '-' || c == '.';
}

int bpParseLine(const char *line, int len, BP_MSG *msg)
{
    BP_TOK tok[BP_MAX_TOKENS];
    int ntok, k, rc;

    if (msg == NULL)
        return BP_E_PARSE;
    memset(msg, 0, sizeof(*msg));
    if (line == NULL || len < 0)
        return BP_E_PARSE;
    if (len > 0 && line[len - 1] == '\r')
        --len;
    if (len > BP_MAX_LINE)
        return BP_E_TOO_LONG;
    for (k = 0; k < len; ++k) {
        unsigned char c = (unsigned char)line[k];
        if ((c < 0x20 && c != '\t') || c >= 0x7F)
            return BP_E_PARSE; /* NUL, other control characters, non-ASCII */
    }
    k = 0;
    while (k < len && isBlank(line[k]))
        ++k;
    if (k < len && (isDigit(line[k]) || line[k] == '-' || line[k] == '+' || line[k] == '.'))
        return parseThesis(line, len, msg);

    ntok = tokenize(line, len, tok, BP_MAX_TOKENS);
    if (ntok <= 0)
        return BP_E_PARSE;
    if (ntok >= 2 && bpParseSeq(tok[1].p, tok[1].n, &msg->seq) != BP_OK)
        msg->seq = 0;

    if (tokEquals(&tok[0], "PICK")) {
        msg->type = BP_MSG_PICK;
        if (msg->seq < 1 || (ntok != 14 && ntok != 15))
            return BP_E_PARSE;
        rc = BP_OK;
        for (k = 0; k < 12; ++k)
            rc = worse(rc, bpParseNumber(tok[k + 2].p, tok[k + 2].n, &msg->m[k]));
        if (ntok == 15) {
            msg->hasApproach = 1;
            rc = worse(rc, bpParseNumber(tok[14].p, tok[14].n, &msg->approach));
        }
        return rc;
    }
    if (tokEquals(&tok[0], "HELLO")) {
        long version = 0;
        msg->type = BP_MSG_HELLO;
        if (msg->seq < 1 || ntok < 3 || ntok > 5)
            return BP_E_PARSE;
        if (tok[2].n > 4 || bpParseSeq(tok[2].p, tok[2].n, &version) != BP_OK)
            return BP_E_PARSE;
        msg->version = (int)version;
        if (ntok >= 4) {
            if (tok[3].n > BP_MAX_SESSION)
                return BP_E_PARSE;
            for (k = 0; k < tok[3].n; ++k) {
                if (!validSessionChar(tok[3].p[k]))
                    return BP_E_PARSE;
            }
            memcpy(msg->session, tok[3].p, (size_t)tok[3].n);
            msg->session[tok[3].n] = '\0';
        }
        if (ntok == 5) {
            if (tok[4].n != BP_MAC_HEX)
                return BP_E_PARSE;
            for (k = 0; k < tok[4].n; ++k) {
                char c = tok[4].p[k];
                if (!(isDigit(c) || (c >= 'a' && c <= 'f')))
                    return BP_E_PARSE;
            }
            memcpy(msg->mac, tok[4].p, (size_t)BP_MAC_HEX);
            msg->mac[BP_MAC_HEX] = '\0';
        }
        return BP_OK;
    }
    if (tokEquals(&tok[0], "JOURNAL")) {
        msg->type = BP_MSG_JOURNAL;
        if (msg->seq < 1 || ntok != 3 || bpParseSeq(tok[2].p, tok[2].n, &msg->target) != BP_OK ||
            msg->target < 1)
            return BP_E_PARSE;
        return BP_OK;
    }
    if (tokEquals(&tok[0], "STATUS") || tokEquals(&tok[0], "HEARTBEAT")) {
        msg->type = tokEquals(&tok[0], "STATUS") ? BP_MSG_STATUS : BP_MSG_HEARTBEAT;
        if (ntok == 1)
            return BP_OK; /* seq 0: no answer wanted */
        if (ntok != 2 || bpParseSeq(tok[1].p, tok[1].n, &msg->seq) != BP_OK)
            return BP_E_PARSE;
        return BP_OK;
    }
    return BP_E_PARSE;
}

/** |v| < 1e6 and finite (NaN fails every comparison). */
static int printable(double v)
{
    return v > -1e6 && v < 1e6;
}

int bpFormatMatrix(char *out, int cap, const double m[12], char sep)
{
    int k, n = 0;
    if (out == NULL || m == NULL || cap < BP_MAX_OUT)
        return -1;
    for (k = 0; k < 12; ++k) {
        if (!printable(m[k]))
            return -1;
    }
    for (k = 0; k < 12; ++k) {
        /* each field is at most 1 + 6 + 1 + 9 = 17 characters: 12 * 18 < BP_MAX_OUT */
        if (k > 0)
            out[n++] = sep;
        n += sprintf(out + n, (k % 4 == 3) ? "%.6f" : "%.9f", m[k]);
    }
    out[n] = '\0';
    return n;
}

int bpFormatPick(char *out, int cap, long seq, const double m[12], int hasApproach,
                 double approach)
{
    int n, r;
    char body[BP_MAX_OUT];
    if (out == NULL || cap < BP_MAX_OUT || seq < 0 || seq > BP_MAX_SEQ)
        return -1;
    r = bpFormatMatrix(body, (int)sizeof(body), m, ' ');
    if (r < 0 || (hasApproach && !printable(approach)))
        return -1;
    if (r + 40 > cap)
        return -1;
    n = sprintf(out, "PICK %ld %s", seq, body);
    if (hasApproach)
        n += sprintf(out + n, " %.6f", approach);
    out[n++] = '\n';
    out[n] = '\0';
    return n;
}
