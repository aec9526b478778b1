/**
 * bp_hmac.h - SHA-256 (FIPS 180-4) and HMAC-SHA256 (RFC 2104) in C89 for the controller, which
 * has no OpenSSL, and the HELLO challenge built on them (robot_link/PROTOCOL.md section 3,
 * "Authentication"). Words are unsigned long masked to 32 bits, so nothing needs <stdint.h>.
 * Checked against RFC 4231's test vectors and against OpenSSL on random inputs
 * (tests/motoplus/test_motoplus_hmac.cpp).
 */
#ifndef BP_HMAC_H
#define BP_HMAC_H

#define BP_SHA256_LEN 32
#define BP_SHA256_BLOCK 64
/** Nonce of a CHALLENGE: 16 bytes, sent as 32 lower-case hex digits. */
#define BP_NONCE_LEN 16

typedef struct {
    unsigned long h[8];
    unsigned long lenLo, lenHi; /**< message length in bytes, 64 bits as two words */
    unsigned char buf[BP_SHA256_BLOCK];
    int bufLen;
} BP_SHA256;

void bpSha256Init(BP_SHA256 *c);
void bpSha256Update(BP_SHA256 *c, const unsigned char *data, unsigned long len);
void bpSha256Final(BP_SHA256 *c, unsigned char out[BP_SHA256_LEN]);

/** HMAC-SHA256(key, msg) (RFC 2104; a key longer than 64 bytes is hashed first). */
void bpHmacSha256(const unsigned char *key, unsigned long keyLen, const unsigned char *msg,
                  unsigned long msgLen, unsigned char out[BP_SHA256_LEN]);

/** Lower-case hex of n bytes into out (2n characters and a NUL). */
void bpHexEncode(const unsigned char *in, int n, char *out);

/**
 * The answer a PC must give to a challenge: hex HMAC-SHA256(secret, nonceHex SP session SP
 * version) with the version in decimal (PROTOCOL.md). out gets 64 hex digits and a NUL.
 */
void bpHelloMac(const unsigned char *secret, int secretLen, const char *nonceHex,
                const char *session, int version, char out[2 * BP_SHA256_LEN + 1]);

/** Compares n bytes in time independent of where they differ. Returns 1 when equal. */
int bpEqualConstTime(const char *a, const char *b, int n);

/**
 * Nonce source: HMAC-SHA256(secret, seed || counter) cut to BP_NONCE_LEN bytes. The seed holds
 * what makes this boot unique (bpNonceSeed); the counter makes each nonce of a boot unique; the
 * keyed hash makes them unpredictable to anyone without the secret.
 */
typedef struct {
    unsigned char seed[BP_SHA256_LEN];
    unsigned long counter;
} BP_NONCE_SRC;

/**
 * Fill src->seed from `boot`, a counter that differs on every start of the application (the
 * server keeps it in a D variable, which the controller keeps across power cycles), and `extra`,
 * entropy the platform has (/dev/urandom on the host; may be NULL). The counter starts at 0.
 */
void bpNonceSeed(BP_NONCE_SRC *src, unsigned long boot, const unsigned char *extra, int extraLen);

/** Next nonce as 32 hex digits and a NUL. */
void bpNonceNext(BP_NONCE_SRC *src, const unsigned char *secret, int secretLen,
                 char out[2 * BP_NONCE_LEN + 1]);

#endif
