// The controller's own SHA-256 and HMAC-SHA256 (motoplus/src/bp_hmac.c, C89, no OpenSSL on
// MotoPlus): RFC 4231's test vectors, OpenSSL on random inputs, the HELLO answer both sides
// compute, and nonces that do not repeat.
#include <gtest/gtest.h>
#include <openssl/evp.h>
#include <openssl/hmac.h>
#include <openssl/sha.h>

#include <random>
#include <set>
#include <string>
#include <vector>

#include "robot_link/line_protocol.hpp"

extern "C" {
#include "bp_config.h"
#include "bp_hmac.h"
#include "bp_session.h"
#include "mp_host.h"
}

namespace {

using Bytes = std::vector<unsigned char>;

std::string hex(const unsigned char* p, std::size_t n) {
  std::string s(2 * n, '\0');
  bpHexEncode(p, static_cast<int>(n), s.data());
  return s;
}

std::string ourHmac(const Bytes& key, const Bytes& msg) {
  unsigned char out[BP_SHA256_LEN];
  bpHmacSha256(key.data(), key.size(), msg.data(), msg.size(), out);
  return hex(out, sizeof(out));
}

std::string sslHmac(const Bytes& key, const Bytes& msg) {
  unsigned char out[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  static const unsigned char kNone = 0;  // OpenSSL refuses a null key even of length 0
  HMAC(EVP_sha256(), key.empty() ? &kNone : key.data(), static_cast<int>(key.size()),
       msg.empty() ? &kNone : msg.data(), msg.size(), out, &len);
  return hex(out, len);
}

Bytes bytes(const std::string& s) { return Bytes(s.begin(), s.end()); }
Bytes fill(unsigned char c, std::size_t n) { return Bytes(n, c); }

TEST(MpHmac, Sha256KnownDigests) {
  auto sha = [](const std::string& m) {
    BP_SHA256 c;
    unsigned char out[BP_SHA256_LEN];
    bpSha256Init(&c);
    bpSha256Update(&c, reinterpret_cast<const unsigned char*>(m.data()), m.size());
    bpSha256Final(&c, out);
    return hex(out, sizeof(out));
  };
  // FIPS 180-4 examples
  EXPECT_EQ(sha(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(sha("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
}

// RFC 4231 section 4, test cases 1-4, 6 and 7 (5 is a truncated output: its first 128 bits).
TEST(MpHmac, Rfc4231Vectors) {
  EXPECT_EQ(ourHmac(fill(0x0b, 20), bytes("Hi There")),
            "b0344c61d8db38535ca8afceaf0bf12b881dc200c9833da726e9376c2e32cff7");
  EXPECT_EQ(ourHmac(bytes("Jefe"), bytes("what do ya want for nothing?")),
            "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843");
  EXPECT_EQ(ourHmac(fill(0xaa, 20), fill(0xdd, 50)),
            "773ea91e36800e46854db8ebd09181a72959098b3ef8c122d9635514ced565fe");
  Bytes k4;
  for (unsigned char c = 1; c <= 25; ++c) k4.push_back(c);
  EXPECT_EQ(ourHmac(k4, fill(0xcd, 50)),
            "82558a389a443c0ea4cc819899f2083a85f0faa3e578f8077a2e3ff46729665b");
  EXPECT_EQ(ourHmac(fill(0x0c, 20), bytes("Test With Truncation")).substr(0, 32),
            "a3b6167473100ee06e0c796c2955552b");
  EXPECT_EQ(
      ourHmac(fill(0xaa, 131), bytes("Test Using Larger Than Block-Size Key - Hash Key First")),
      "60e431591ee0b67f0d8a26aacbf5b77f8e0bc6213728c5140546040f0ee37f54");
  EXPECT_EQ(ourHmac(fill(0xaa, 131),
                    bytes("This is a test using a larger than block-size key and a larger than "
                          "block-size data. The key needs to be hashed before being used by the "
                          "HMAC algorithm.")),
            "9b09ffa71b942fcb27635fbcd5b0e944bfdc63644f0713938a7f51535c3a35e2");
}

// Random keys and messages, every length around the 55/56/64-byte padding edges, against OpenSSL.
TEST(MpHmac, AgreesWithOpenSslOnRandomInputs) {
  std::mt19937 rng(34);
  std::uniform_int_distribution<int> byte(0, 255);
  int checked = 0;
  for (std::size_t klen : {0, 1, 16, 31, 32, 63, 64, 65, 127, 128, 200}) {
    for (std::size_t mlen = 0; mlen < 300; mlen += (mlen < 130 ? 1 : 17)) {
      Bytes k(klen), m(mlen);
      for (auto& c : k) c = static_cast<unsigned char>(byte(rng));
      for (auto& c : m) c = static_cast<unsigned char>(byte(rng));
      ASSERT_EQ(ourHmac(k, m), sslHmac(k, m)) << "key " << klen << " msg " << mlen;
      ++checked;
    }
  }
  // a message fed in pieces hashes as the whole
  Bytes m(1000);
  for (auto& c : m) c = static_cast<unsigned char>(byte(rng));
  BP_SHA256 c;
  unsigned char a[BP_SHA256_LEN], b[SHA256_DIGEST_LENGTH];
  bpSha256Init(&c);
  for (std::size_t at = 0; at < m.size(); at += 37)
    bpSha256Update(&c, m.data() + at, std::min<std::size_t>(37, m.size() - at));
  bpSha256Final(&c, a);
  SHA256(m.data(), m.size(), b);
  EXPECT_EQ(hex(a, 32), hex(b, 32));
  EXPECT_GT(checked, 1000);
}

// The HELLO answer: the controller's C and the PC's OpenSSL code agree, and it depends on every
// field (PROTOCOL.md section 3).
TEST(MpHmac, HelloAnswerIsTheSameOnBothSides) {
  const std::string secret = "a-cell-secret-of-some-length";
  const std::string nonce = "00112233445566778899aabbccddeeff";
  char mac[2 * BP_SHA256_LEN + 1];
  bpHelloMac(reinterpret_cast<const unsigned char*>(secret.data()), static_cast<int>(secret.size()),
             nonce.c_str(), "pc-1", 2, mac);
  EXPECT_EQ(std::string(mac), binpick::line::helloMac(secret, nonce, "pc-1", 2));
  EXPECT_EQ(std::string(mac), sslHmac(bytes(secret), bytes(nonce + " pc-1 2")));
  EXPECT_NE(std::string(mac), binpick::line::helloMac(secret, nonce, "pc-2", 2));
  EXPECT_NE(std::string(mac), binpick::line::helloMac(secret, nonce, "pc-1", 1));
  EXPECT_NE(std::string(mac), binpick::line::helloMac(secret + "x", nonce, "pc-1", 2));
  EXPECT_NE(std::string(mac),
            binpick::line::helloMac(secret, "10112233445566778899aabbccddeeff", "pc-1", 2));
}

// Nonces: unique within a boot (the counter), different across boots (the boot counter in
// D010, which bpSessionInit increments), and different with the same boot count when the
// platform has entropy.
TEST(MpHmac, NoncesDoNotRepeat) {
  const unsigned char key[] = "0123456789abcdef";
  std::set<std::string> seen;
  BP_NONCE_SRC a, b;
  bpNonceSeed(&a, 1, nullptr, 0);
  bpNonceSeed(&b, 2, nullptr, 0);
  char n[2 * BP_NONCE_LEN + 1];
  for (int k = 0; k < 5000; ++k) {
    bpNonceNext(&a, key, 16, n);
    EXPECT_EQ(std::string(n).size(), 32u);
    seen.insert(n);
    bpNonceNext(&b, key, 16, n);
    seen.insert(n);
  }
  EXPECT_EQ(seen.size(), 10000u);

  mpHostReset();
  BP_CONFIG cfg;
  bpConfigDefaults(&cfg);
  cfg.verbose = 0;
  BP_SESSION s1, s2;
  bpSessionInit(&s1, &cfg);
  bpSessionInit(&s2, &cfg);
  MP_USR_VAR_INFO d{};
  d.var_type = MP_VAR_D;
  d.var_no = BP_DVAR_BOOT;
  ASSERT_EQ(mpGetUserVars(&d), OK);
  EXPECT_EQ(d.val.d, 2);  // one increment per start
  EXPECT_NE(std::string(reinterpret_cast<char*>(s1.nonces.seed), 32),
            std::string(reinterpret_cast<char*>(s2.nonces.seed), 32));
  // a boot counter that cannot be kept is an alarm
  mpHostClearAlarms();
  mpHostInjectVarFault(1, MP_VAR_D, BP_DVAR_BOOT, 0, 1);
  bpSessionInit(&s1, &cfg);
  MP_HOST_ALARM alarm;
  ASSERT_EQ(mpHostGetAlarm(0, &alarm), 0);
  EXPECT_EQ(alarm.code, BP_ALM_SERVER);
}

// The controller's configuration file and the secret's rules.
TEST(MpHmac, ConfigFileAndSecret) {
  BP_CONFIG cfg;
  bpConfigDefaults(&cfg);
  char err[200];
  const std::string text =
      "# binpick controller\nport 11001\nheartbeat_ms 500\npc_timeout_ms 3000\n"
      "workspace 0 1400 -900 900 -700 400\nsecret   s3cret-of-16-bytes!  \n";
  ASSERT_EQ(bpConfigParse(&cfg, text.data(), static_cast<int>(text.size()), err, sizeof(err)), 0)
      << err;
  EXPECT_EQ(cfg.port, 11001);
  EXPECT_EQ(cfg.heartbeatMs, 500);
  EXPECT_EQ(cfg.pcTimeoutMs, 3000);
  EXPECT_EQ(cfg.boxMax[0], 1400.0);
  EXPECT_EQ(std::string(reinterpret_cast<char*>(cfg.secret), cfg.secretLen), "s3cret-of-16-bytes!");
  auto bad = [&](const std::string& t) {
    BP_CONFIG c;
    bpConfigDefaults(&c);
    EXPECT_NE(bpConfigParse(&c, t.data(), static_cast<int>(t.size()), err, sizeof(err)), 0) << t;
    return std::string(err);
  };
  EXPECT_NE(bad("secret short\n").find("expected 16 to 128"), std::string::npos);
  EXPECT_EQ(bad("secret short\n").find("short"), std::string::npos);  // never quoted
  EXPECT_NE(bad("port 70000\n").find("line 1: key port"), std::string::npos);
  EXPECT_NE(bad("\nprot 1\n").find("line 2: unknown key 'prot'"), std::string::npos);
  EXPECT_NE(bad("workspace 0 1 2\n").find("workspace"), std::string::npos);
  EXPECT_NE(bad("workspace 5 1 0 1 0 1\n").find("min below"), std::string::npos);
  EXPECT_NE(bad("secret_file /nonexistent/x\n").find("cannot read secret file"), std::string::npos);
}

}  // namespace
