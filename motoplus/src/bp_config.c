/**
 * bp_config.c - default configuration of the controller application, and its configuration
 * file (bp_config.h). Only C89 stdio: fopen/fread exist in the MotoPlus libc.
 */
#include <stdio.h>
#include <string.h>
#include "bp_config.h"
#include "bp_parser.h"

BP_CONFIG g_bpConfig = {
    11000, 0UL,
    {0.0, -1000.0, -800.0}, {1500.0, 1000.0, 500.0},
    1e-3, 100.0, 500.0, 1000, 8, 1, 5000, 10000, {0}, 0
};

#ifdef BP_HOST
const char *g_bpConfigFile = NULL; /* the simulator and the tests fill g_bpConfig themselves */
#else
const char *g_bpConfigFile = BP_CONFIG_PATH;
#endif

void bpConfigDefaults(BP_CONFIG *cfg)
{
    memset(cfg, 0, sizeof(*cfg));
    cfg->port = 11000;
    cfg->bindAddr = 0UL;
    cfg->boxMin[0] = 0.0;
    cfg->boxMin[1] = -1000.0;
    cfg->boxMin[2] = -800.0;
    cfg->boxMax[0] = 1500.0;
    cfg->boxMax[1] = 1000.0;
    cfg->boxMax[2] = 500.0;
    cfg->orthoTol = 1e-3;
    cfg->defaultApproach = 100.0;
    cfg->maxApproach = 500.0;
    cfg->heartbeatMs = 1000;
    cfg->pollMs = 8;
    cfg->verbose = 1;
    cfg->pcTimeoutMs = 5000;
    cfg->authTimeoutMs = 10000;
    cfg->secretLen = 0;
}

/** Copy a message into err (cut to errCap). */
static void setErr(char *err, int errCap, const char *a, const char *b)
{
    size_t n;
    if (err == NULL || errCap <= 0)
        return;
    err[0] = '\0';
    n = strlen(a);
    if (n > (size_t)errCap - 1)
        n = (size_t)errCap - 1;
    memcpy(err, a, n);
    err[n] = '\0';
    if (b != NULL) {
        size_t m = strlen(b);
        if (m > (size_t)errCap - 1 - n)
            m = (size_t)errCap - 1 - n;
        memcpy(err + n, b, m);
        err[n + m] = '\0';
    }
}

int bpConfigSetSecret(BP_CONFIG *cfg, const char *text, int len, char *err, int errCap)
{
    char msg[96];
    while (len > 0 && (text[len - 1] == '\n' || text[len - 1] == '\r' || text[len - 1] == ' ' ||
                       text[len - 1] == '\t'))
        --len;
    if (len < BP_SECRET_MIN || len > BP_SECRET_MAX) {
        sprintf(msg, "secret has %d bytes, expected %d to %d", len, BP_SECRET_MIN, BP_SECRET_MAX);
        setErr(err, errCap, msg, NULL);
        return -1;
    }
    memcpy(cfg->secret, text, (size_t)len);
    cfg->secretLen = len;
    return 0;
}

/** Read at most cap bytes of a file; -1 when it cannot be opened or is longer. */
static int readFile(const char *path, char *buf, int cap)
{
    FILE *f = fopen(path, "rb");
    size_t n;
    int more;
    if (f == NULL)
        return -1;
    n = fread(buf, 1, (size_t)cap, f);
    more = fgetc(f) != EOF;
    if (fclose(f) != 0 || more)
        return -1;
    return (int)n;
}

int bpConfigReadSecretFile(BP_CONFIG *cfg, const char *path, char *err, int errCap)
{
    char buf[1024];
    char why[96];
    int n = readFile(path, buf, (int)sizeof(buf));
    int rc;
    if (n < 0) {
        setErr(err, errCap, "cannot read secret file (missing, unreadable or over 1 KB): ", path);
        return -1;
    }
    rc = bpConfigSetSecret(cfg, buf, n, why, (int)sizeof(why));
    memset(buf, 0, sizeof(buf));
    if (rc != 0) {
        setErr(err, errCap, why, NULL);
        return -1;
    }
    return 0;
}

/** Strict integer in [lo, hi] from a token. */
static int parseInt(const char *s, int len, long lo, long hi, long *out)
{
    double v;
    if (bpParseNumber(s, len, &v) != BP_OK || v != (double)(long)v || v < (double)lo ||
        v > (double)hi)
        return -1;
    *out = (long)v;
    return 0;
}

static int isBlank(char c) { return c == ' ' || c == '\t'; }

int bpConfigParse(BP_CONFIG *cfg, const char *text, int len, char *err, int errCap)
{
    int pos = 0, lineNo = 0;
    char msg[160];
    while (pos < len) {
        int end = pos, k, keyLen, valStart, valEnd;
        const char *key;
        long v;
        ++lineNo;
        while (end < len && text[end] != '\n')
            ++end;
        k = pos;
        pos = end + 1;
        valEnd = end;
        while (k < valEnd && isBlank(text[k]))
            ++k;
        if (k == valEnd || text[k] == '#')
            continue;
        key = text + k;
        keyLen = 0;
        while (k + keyLen < valEnd && !isBlank(text[k + keyLen]))
            ++keyLen;
        valStart = k + keyLen;
        while (valStart < valEnd && isBlank(text[valStart]))
            ++valStart;
        while (valEnd > valStart && (isBlank(text[valEnd - 1]) || text[valEnd - 1] == '\r'))
            --valEnd;
        if (keyLen > 32) {
            sprintf(msg, "line %d: key too long", lineNo);
            setErr(err, errCap, msg, NULL);
            return -1;
        }
#define KEY_IS(name) (keyLen == (int)strlen(name) && memcmp(key, name, (size_t)keyLen) == 0)
        if (KEY_IS("secret")) {
            char why[96];
            if (bpConfigSetSecret(cfg, text + valStart, valEnd - valStart, why,
                                  (int)sizeof(why)) != 0) {
                sprintf(msg, "line %d: key secret: %s", lineNo, why);
                setErr(err, errCap, msg, NULL);
                return -1;
            }
        } else if (KEY_IS("secret_file")) {
            char path[256], why[200];
            if (valEnd - valStart <= 0 || valEnd - valStart >= (int)sizeof(path)) {
                sprintf(msg, "line %d: key secret_file: expected a path", lineNo);
                setErr(err, errCap, msg, NULL);
                return -1;
            }
            memcpy(path, text + valStart, (size_t)(valEnd - valStart));
            path[valEnd - valStart] = '\0';
            if (bpConfigReadSecretFile(cfg, path, why, (int)sizeof(why)) != 0) {
                sprintf(msg, "line %d: key secret_file: ", lineNo);
                setErr(err, errCap, msg, why);
                return -1;
            }
        } else if (KEY_IS("workspace")) {
            double b[6];
            int i, p = valStart;
            for (i = 0; i < 6; ++i) {
                int q;
                while (p < valEnd && isBlank(text[p]))
                    ++p;
                q = p;
                while (q < valEnd && !isBlank(text[q]))
                    ++q;
                if (q == p || bpParseNumber(text + p, q - p, &b[i]) != BP_OK)
                    break;
                p = q;
            }
            while (p < valEnd && isBlank(text[p]))
                ++p;
            if (i < 6 || p != valEnd || !(b[0] < b[1] && b[2] < b[3] && b[4] < b[5])) {
                sprintf(msg, "line %d: key workspace: expected x0 x1 y0 y1 z0 z1 [mm], each "
                             "min below its max", lineNo);
                setErr(err, errCap, msg, NULL);
                return -1;
            }
            for (i = 0; i < 3; ++i) {
                cfg->boxMin[i] = b[2 * i];
                cfg->boxMax[i] = b[2 * i + 1];
            }
        } else {
            long lo = 0, hi = 0;
            int *target = NULL;
            if (KEY_IS("port")) {
                lo = 1;
                hi = 65535;
            } else if (KEY_IS("heartbeat_ms")) {
                lo = 10;
                hi = 600000;
                target = &cfg->heartbeatMs;
            } else if (KEY_IS("pc_timeout_ms")) {
                lo = 100;
                hi = 600000;
                target = &cfg->pcTimeoutMs;
            } else if (KEY_IS("auth_timeout_ms")) {
                lo = 100;
                hi = 600000;
                target = &cfg->authTimeoutMs;
            } else if (KEY_IS("verbose")) {
                lo = 0;
                hi = 2;
                target = &cfg->verbose;
            } else {
                sprintf(msg, "line %d: unknown key '%.*s'", lineNo, keyLen, key);
                setErr(err, errCap, msg, NULL);
                return -1;
            }
            if (parseInt(text + valStart, valEnd - valStart, lo, hi, &v) != 0) {
                sprintf(msg, "line %d: key %.*s: expected an integer %ld..%ld", lineNo, keyLen, key,
                        lo, hi);
                setErr(err, errCap, msg, NULL);
                return -1;
            }
            if (target != NULL)
                *target = (int)v;
            else
                cfg->port = (unsigned short)v;
        }
#undef KEY_IS
    }
    return 0;
}

int bpConfigLoad(BP_CONFIG *cfg, const char *path, char *err, int errCap)
{
    char buf[8192];
    int n = readFile(path, buf, (int)sizeof(buf));
    int rc;
    if (n < 0) {
        setErr(err, errCap, "cannot read configuration file (missing, unreadable or over 8 KB): ",
               path);
        return -1;
    }
    rc = bpConfigParse(cfg, buf, n, err, errCap);
    memset(buf, 0, sizeof(buf)); /* it may hold the secret */
    return rc;
}
