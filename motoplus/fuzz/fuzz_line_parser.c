/**
 * fuzz_line_parser.c - libFuzzer target for the line protocol parser (bp_parser.c).
 * Properties checked beyond "no crash / no UB": a line that parses as PICK formats back to a
 * line that parses to the same numbers, and every accepted number is finite.
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include "bp_parser.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    BP_MSG msg, again;
    char out[BP_MAX_OUT];
    int rc, k, n;
    double v;

    if (size > 4096)
        return 0;
    rc = bpParseLine((const char *)data, (int)size, &msg);
    if (rc == BP_OK && (msg.type == BP_MSG_PICK || msg.type == BP_MSG_THESIS)) {
        for (k = 0; k < 12; ++k) {
            if (!isfinite(msg.m[k]))
                abort();
        }
        n = bpFormatPick(out, (int)sizeof(out), msg.type == BP_MSG_PICK ? msg.seq : 1,
                         msg.m, msg.hasApproach, msg.approach);
        if (n > 0 && n - 1 <= BP_MAX_LINE) {
            if (bpParseLine(out, n - 1, &again) != BP_OK || again.type != BP_MSG_PICK)
                abort();
            for (k = 0; k < 12; ++k) {
                double tol = 1e-6 * (1.0 + fabs(msg.m[k]));
                if (fabs(again.m[k] - msg.m[k]) > tol)
                    abort();
            }
        }
    }
    if (bpParseNumber((const char *)data, (int)size, &v) == BP_OK && !isfinite(v))
        abort();
    return 0;
}
