/**
 * fuzz_hses.c - libFuzzer target for the HSES codec and request handler (hses.c).
 * Every input is decoded as a request and as an answer; requests are executed against the host
 * controller state, and any answer produced must decode, echo the request id and be at most
 * HSES_MAX_PACKET bytes (docs/yaskawa.md "Transport": max data 479 bytes).
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include "hses.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    hses_request rq;
    hses_answer an;
    uint8_t ans[HSES_MAX_PACKET];
    size_t n;

    (void)hses_decode_answer(data, size, &an);
    (void)hses_decode_request(data, size, &rq);
    n = hses_handle(data, size, ans, sizeof(ans));
    if (n > 0) {
        if (n > sizeof(ans) || hses_decode_answer(ans, n, &an) != 0)
            abort();
        if (an.req_id != data[11] || an.ack != 1 || an.block != HSES_BLOCK_ANSWER)
            abort();
    }
    return 0;
}
