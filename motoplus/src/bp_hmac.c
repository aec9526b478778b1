/** bp_hmac.c - see bp_hmac.h. SHA-256 as in FIPS 180-4 section 6.2. */
#include <string.h>
#include <stdio.h>
#include "bp_hmac.h"

#define M32 0xFFFFFFFFUL
#define ROTR(x, n) ((((x) >> (n)) | ((x) << (32 - (n)))) & M32)

static const unsigned long K[64] = {
    0x428a2f98UL, 0x71374491UL, 0xb5c0fbcfUL, 0xe9b5dba5UL, 0x3956c25bUL, 0x59f111f1UL,
    0x923f82a4UL, 0xab1c5ed5UL, 0xd807aa98UL, 0x12835b01UL, 0x243185beUL, 0x550c7dc3UL,
    0x72be5d74UL, 0x80deb1feUL, 0x9bdc06a7UL, 0xc19bf174UL, 0xe49b69c1UL, 0xefbe4786UL,
    0x0fc19dc6UL, 0x240ca1ccUL, 0x2de92c6fUL, 0x4a7484aaUL, 0x5cb0a9dcUL, 0x76f988daUL,
    0x983e5152UL, 0xa831c66dUL, 0xb00327c8UL, 0xbf597fc7UL, 0xc6e00bf3UL, 0xd5a79147UL,
    0x06ca6351UL, 0x14292967UL, 0x27b70a85UL, 0x2e1b2138UL, 0x4d2c6dfcUL, 0x53380d13UL,
    0x650a7354UL, 0x766a0abbUL, 0x81c2c92eUL, 0x92722c85UL, 0xa2bfe8a1UL, 0xa81a664bUL,
    0xc24b8b70UL, 0xc76c51a3UL, 0xd192e819UL, 0xd6990624UL, 0xf40e3585UL, 0x106aa070UL,
    0x19a4c116UL, 0x1e376c08UL, 0x2748774cUL, 0x34b0bcb5UL, 0x391c0cb3UL, 0x4ed8aa4aUL,
    0x5b9cca4fUL, 0x682e6ff3UL, 0x748f82eeUL, 0x78a5636fUL, 0x84c87814UL, 0x8cc70208UL,
    0x90befffaUL, 0xa4506cebUL, 0xbef9a3f7UL, 0xc67178f2UL};

static void block(BP_SHA256 *c, const unsigned char *p)
{
    unsigned long w[64], a, b, cc, d, e, f, g, h, t1, t2;
    int i;
    for (i = 0; i < 16; ++i)
        w[i] = ((unsigned long)p[4 * i] << 24) | ((unsigned long)p[4 * i + 1] << 16) |
               ((unsigned long)p[4 * i + 2] << 8) | (unsigned long)p[4 * i + 3];
    for (i = 16; i < 64; ++i) {
        unsigned long s0 = ROTR(w[i - 15], 7) ^ ROTR(w[i - 15], 18) ^ (w[i - 15] >> 3);
        unsigned long s1 = ROTR(w[i - 2], 17) ^ ROTR(w[i - 2], 19) ^ (w[i - 2] >> 10);
        w[i] = (w[i - 16] + s0 + w[i - 7] + s1) & M32;
    }
    a = c->h[0];
    b = c->h[1];
    cc = c->h[2];
    d = c->h[3];
    e = c->h[4];
    f = c->h[5];
    g = c->h[6];
    h = c->h[7];
    for (i = 0; i < 64; ++i) {
        t1 = (h + (ROTR(e, 6) ^ ROTR(e, 11) ^ ROTR(e, 25)) + ((e & f) ^ ((~e & M32) & g)) + K[i] +
              w[i]) & M32;
        t2 = ((ROTR(a, 2) ^ ROTR(a, 13) ^ ROTR(a, 22)) + ((a & b) ^ (a & cc) ^ (b & cc))) & M32;
        h = g;
        g = f;
        f = e;
        e = (d + t1) & M32;
        d = cc;
        cc = b;
        b = a;
        a = (t1 + t2) & M32;
    }
    c->h[0] = (c->h[0] + a) & M32;
    c->h[1] = (c->h[1] + b) & M32;
    c->h[2] = (c->h[2] + cc) & M32;
    c->h[3] = (c->h[3] + d) & M32;
    c->h[4] = (c->h[4] + e) & M32;
    c->h[5] = (c->h[5] + f) & M32;
    c->h[6] = (c->h[6] + g) & M32;
    c->h[7] = (c->h[7] + h) & M32;
}

void bpSha256Init(BP_SHA256 *c)
{
    static const unsigned long h0[8] = {0x6a09e667UL, 0xbb67ae85UL, 0x3c6ef372UL, 0xa54ff53aUL,
                                        0x510e527fUL, 0x9b05688cUL, 0x1f83d9abUL, 0x5be0cd19UL};
    memcpy(c->h, h0, sizeof(h0));
    c->lenLo = 0;
    c->lenHi = 0;
    c->bufLen = 0;
}

void bpSha256Update(BP_SHA256 *c, const unsigned char *data, unsigned long len)
{
    unsigned long k;
    for (k = 0; k < len; ++k) {
        c->buf[c->bufLen++] = data[k];
        if (c->bufLen == BP_SHA256_BLOCK) {
            block(c, c->buf);
            c->bufLen = 0;
        }
    }
    c->lenLo = (c->lenLo + len) & M32;
    if (c->lenLo < (len & M32))
        c->lenHi = (c->lenHi + 1) & M32;
    c->lenHi = (c->lenHi + ((len >> 16) >> 16)) & M32;
}

void bpSha256Final(BP_SHA256 *c, unsigned char out[BP_SHA256_LEN])
{
    /* length in bits, big endian, after a 0x80 byte and zeros up to 56 mod 64 */
    unsigned long bitsHi = ((c->lenHi << 3) | (c->lenLo >> 29)) & M32;
    unsigned long bitsLo = (c->lenLo << 3) & M32;
    unsigned char pad = 0x80;
    unsigned char len[8];
    int i;
    for (i = 0; i < 4; ++i) {
        len[i] = (unsigned char)((bitsHi >> (24 - 8 * i)) & 0xFF);
        len[4 + i] = (unsigned char)((bitsLo >> (24 - 8 * i)) & 0xFF);
    }
    c->buf[c->bufLen++] = pad;
    if (c->bufLen > 56) {
        while (c->bufLen < BP_SHA256_BLOCK)
            c->buf[c->bufLen++] = 0;
        block(c, c->buf);
        c->bufLen = 0;
    }
    while (c->bufLen < 56)
        c->buf[c->bufLen++] = 0;
    memcpy(c->buf + 56, len, 8);
    block(c, c->buf);
    c->bufLen = 0;
    for (i = 0; i < 8; ++i) {
        out[4 * i] = (unsigned char)((c->h[i] >> 24) & 0xFF);
        out[4 * i + 1] = (unsigned char)((c->h[i] >> 16) & 0xFF);
        out[4 * i + 2] = (unsigned char)((c->h[i] >> 8) & 0xFF);
        out[4 * i + 3] = (unsigned char)(c->h[i] & 0xFF);
    }
}

void bpHmacSha256(const unsigned char *key, unsigned long keyLen, const unsigned char *msg,
                  unsigned long msgLen, unsigned char out[BP_SHA256_LEN])
{
    unsigned char k0[BP_SHA256_BLOCK], pad[BP_SHA256_BLOCK], inner[BP_SHA256_LEN];
    BP_SHA256 c;
    int i;
    memset(k0, 0, sizeof(k0));
    if (keyLen > BP_SHA256_BLOCK) {
        bpSha256Init(&c);
        bpSha256Update(&c, key, keyLen);
        bpSha256Final(&c, k0);
    } else if (keyLen > 0) {
        memcpy(k0, key, (size_t)keyLen);
    }
    for (i = 0; i < BP_SHA256_BLOCK; ++i)
        pad[i] = (unsigned char)(k0[i] ^ 0x36);
    bpSha256Init(&c);
    bpSha256Update(&c, pad, BP_SHA256_BLOCK);
    bpSha256Update(&c, msg, msgLen);
    bpSha256Final(&c, inner);
    for (i = 0; i < BP_SHA256_BLOCK; ++i)
        pad[i] = (unsigned char)(k0[i] ^ 0x5c);
    bpSha256Init(&c);
    bpSha256Update(&c, pad, BP_SHA256_BLOCK);
    bpSha256Update(&c, inner, BP_SHA256_LEN);
    bpSha256Final(&c, out);
    memset(k0, 0, sizeof(k0)); /* no key material left on the stack */
    memset(pad, 0, sizeof(pad));
}

void bpHexEncode(const unsigned char *in, int n, char *out)
{
    static const char digits[] = "0123456789abcdef";
    int i;
    for (i = 0; i < n; ++i) {
        out[2 * i] = digits[(in[i] >> 4) & 0xF];
        out[2 * i + 1] = digits[in[i] & 0xF];
    }
    out[2 * n] = '\0';
}

void bpHelloMac(const unsigned char *secret, int secretLen, const char *nonceHex,
                const char *session, int version, char out[2 * BP_SHA256_LEN + 1])
{
    char msg[2 * BP_NONCE_LEN + 64];
    unsigned char mac[BP_SHA256_LEN];
    size_t n = strlen(nonceHex), m = strlen(session);
    if (n > 2 * BP_NONCE_LEN)
        n = 2 * BP_NONCE_LEN;
    if (m > 32)
        m = 32;
    memcpy(msg, nonceHex, n);
    msg[n] = ' ';
    memcpy(msg + n + 1, session, m);
    sprintf(msg + n + 1 + m, " %d", version);
    bpHmacSha256(secret, (unsigned long)secretLen, (const unsigned char *)msg,
                 (unsigned long)strlen(msg), mac);
    bpHexEncode(mac, BP_SHA256_LEN, out);
}

int bpEqualConstTime(const char *a, const char *b, int n)
{
    unsigned char d = 0;
    int i;
    for (i = 0; i < n; ++i)
        d = (unsigned char)(d | ((unsigned char)a[i] ^ (unsigned char)b[i]));
    return d == 0;
}

void bpNonceSeed(BP_NONCE_SRC *src, unsigned long boot, const unsigned char *extra, int extraLen)
{
    BP_SHA256 c;
    unsigned char b[4];
    b[0] = (unsigned char)((boot >> 24) & 0xFF);
    b[1] = (unsigned char)((boot >> 16) & 0xFF);
    b[2] = (unsigned char)((boot >> 8) & 0xFF);
    b[3] = (unsigned char)(boot & 0xFF);
    bpSha256Init(&c);
    bpSha256Update(&c, b, 4);
    if (extra != NULL && extraLen > 0)
        bpSha256Update(&c, extra, (unsigned long)extraLen);
    bpSha256Final(&c, src->seed);
    src->counter = 0;
}

void bpNonceNext(BP_NONCE_SRC *src, const unsigned char *secret, int secretLen,
                 char out[2 * BP_NONCE_LEN + 1])
{
    unsigned char msg[BP_SHA256_LEN + 4], mac[BP_SHA256_LEN];
    unsigned long n = src->counter;
    memcpy(msg, src->seed, BP_SHA256_LEN);
    msg[BP_SHA256_LEN] = (unsigned char)((n >> 24) & 0xFF);
    msg[BP_SHA256_LEN + 1] = (unsigned char)((n >> 16) & 0xFF);
    msg[BP_SHA256_LEN + 2] = (unsigned char)((n >> 8) & 0xFF);
    msg[BP_SHA256_LEN + 3] = (unsigned char)(n & 0xFF);
    src->counter = (src->counter + 1) & M32;
    bpHmacSha256(secret, (unsigned long)secretLen, msg, (unsigned long)sizeof(msg), mac);
    bpHexEncode(mac, BP_NONCE_LEN, out);
}
