// Line protocol parser of the MotoPlus application (motoplus/src/bp_parser.c), host build.
#include <gtest/gtest.h>

#include <clocale>
#include <cmath>
#include <cstdlib>
#include <random>
#include <string>

extern "C" {
#include "bp_parser.h"
}

namespace {

int parse(const std::string& line, BP_MSG* msg) {
  return bpParseLine(line.data(), static_cast<int>(line.size()), msg);
}

int number(const std::string& s, double* v) {
  return bpParseNumber(s.data(), static_cast<int>(s.size()), v);
}

const char* kIdentityPick = "PICK 7 1 0 0 500 0 1 0 0 0 0 1 -400";

TEST(MpParser, PickFields) {
  BP_MSG m;
  ASSERT_EQ(parse(kIdentityPick, &m), BP_OK);
  EXPECT_EQ(m.type, BP_MSG_PICK);
  EXPECT_EQ(m.seq, 7);
  EXPECT_EQ(m.hasApproach, 0);
  const double want[12] = {1, 0, 0, 500, 0, 1, 0, 0, 0, 0, 1, -400};
  for (int k = 0; k < 12; ++k) EXPECT_EQ(m.m[k], want[k]) << k;
  ASSERT_EQ(parse(std::string(kIdentityPick) + " 75.5", &m), BP_OK);
  EXPECT_EQ(m.hasApproach, 1);
  EXPECT_EQ(m.approach, 75.5);
  // tabs, several blanks and a trailing CR (telnet) are accepted
  ASSERT_EQ(parse("PICK\t8  1 0 0 500 0 1 0 0 0 0 1 -400 \r", &m), BP_OK);
  EXPECT_EQ(m.seq, 8);
}

TEST(MpParser, NumbersExactAndStrict) {
  std::setlocale(LC_NUMERIC, "C");
  const char* good[] = {"0", "-0", "0.1", "-2.5e-3", "1E3", "+.5", "5.", "647.683288574",
                        "-0.000037", "123456789012345678", "1e-30", "0.30000000000000004",
                        "-444.563415527", "9.999999999e5"};
  for (const char* s : good) {
    double v = -1;
    ASSERT_EQ(number(s, &v), BP_OK) << s;
    double ref = std::strtod(s, nullptr);
    EXPECT_NEAR(v, ref, std::fabs(ref) * 1e-15) << s;
  }
  double v = 0;
  ASSERT_EQ(number("0.1", &v), BP_OK);
  EXPECT_EQ(v, 0.1);  // exactly the double strtod gives
  ASSERT_EQ(number("-2.5e-3", &v), BP_OK);
  EXPECT_EQ(v, -0.0025);

  const char* parse_err[] = {"", "+", "-", ".", "e5", "1e", "1e+", "1.2.3", "1,5", "0x10",
                             " 1", "1 ", "1f", "--1", "1..2", "١", "1e5.0", "+-1", "1_000"};
  for (const char* s : parse_err) EXPECT_EQ(number(s, &v), BP_E_PARSE) << "'" << s << "'";
  const char* nan_err[] = {"nan", "NaN", "-nan", "inf", "-Infinity", "INF", "1e999",
                           "-1e400", "99999999999999999999e290", "nan(0x1)"};
  for (const char* s : nan_err) EXPECT_EQ(number(s, &v), BP_E_NAN) << s;
  ASSERT_EQ(number("1e-999", &v), BP_OK);
  EXPECT_EQ(v, 0.0);
  std::string nul("1\0" "5", 3);
  EXPECT_EQ(number(nul, &v), BP_E_PARSE);
}

TEST(MpParser, RoundTripRandomPicks) {
  std::mt19937 rng(42);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> pos(-1500.0, 1500.0), appr(0.0, 500.0);
  for (int trial = 0; trial < 2000; ++trial) {
    // random rotation from a random unit quaternion
    double q[4] = {g(rng), g(rng), g(rng), g(rng)};
    double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (double& x : q) x /= n;
    const double w = q[0], x = q[1], y = q[2], z = q[3];
    const double R[3][3] = {{1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)},
                            {2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)},
                            {2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)}};
    double m[12];
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) m[4 * r + c] = R[r][c];
      m[4 * r + 3] = pos(rng);
    }
    const bool has_appr = trial % 2 == 0;
    const double a = appr(rng);
    char line[BP_MAX_OUT];
    const long seq = 1 + trial * 4099L;
    int len = bpFormatPick(line, sizeof(line), seq, m, has_appr, a);
    ASSERT_GT(len, 0);
    ASSERT_LE(len - 1, BP_MAX_LINE);
    ASSERT_EQ(line[len - 1], '\n');
    BP_MSG msg;
    ASSERT_EQ(bpParseLine(line, len - 1, &msg), BP_OK) << line;
    EXPECT_EQ(msg.seq, seq);
    EXPECT_EQ(msg.hasApproach, has_appr ? 1 : 0);
    for (int k = 0; k < 12; ++k)
      EXPECT_NEAR(msg.m[k], m[k], (k % 4 == 3) ? 5.1e-7 : 5.1e-10) << line;
    if (has_appr) {
      EXPECT_NEAR(msg.approach, a, 5.1e-7);
    }
  }
}

TEST(MpParser, MalformedPickLines) {
  BP_MSG m;
  // too few / too many numbers: parse error that still names the sequence number
  EXPECT_EQ(parse("PICK 9 1 0 0 500 0 1 0 0 0 0 1", &m), BP_E_PARSE);
  EXPECT_EQ(m.seq, 9);
  EXPECT_EQ(parse("PICK 9 1 0 0 500 0 1 0 0 0 0 1 -400 10 11", &m), BP_E_PARSE);
  EXPECT_EQ(parse("PICK 9", &m), BP_E_PARSE);
  // NaN / inf / overflow are "nan", with the sequence number
  EXPECT_EQ(parse("PICK 10 nan 0 0 500 0 1 0 0 0 0 1 -400", &m), BP_E_NAN);
  EXPECT_EQ(m.seq, 10);
  EXPECT_EQ(parse("PICK 11 1 0 0 inf 0 1 0 0 0 0 1 -400", &m), BP_E_NAN);
  EXPECT_EQ(parse("PICK 12 1 0 0 1e999 0 1 0 0 0 0 1 -400", &m), BP_E_NAN);
  EXPECT_EQ(parse("PICK 13 1 0 0 500 0 1 0 0 0 0 1 -400 NaN", &m), BP_E_NAN);
  // trailing garbage, commas in a PICK line
  EXPECT_EQ(parse("PICK 14 1 0 0 500x 0 1 0 0 0 0 1 -400", &m), BP_E_PARSE);
  EXPECT_EQ(parse("PICK 14 1,0,0,500,0,1,0,0,0,0,1,-400", &m), BP_E_PARSE);
  // sequence number: 1..9 digits, not 0, not signed
  EXPECT_EQ(parse("PICK 0 1 0 0 500 0 1 0 0 0 0 1 -400", &m), BP_E_PARSE);
  EXPECT_EQ(parse("PICK -3 1 0 0 500 0 1 0 0 0 0 1 -400", &m), BP_E_PARSE);
  EXPECT_EQ(m.seq, 0);
  EXPECT_EQ(parse("PICK 1234567890 1 0 0 500 0 1 0 0 0 0 1 -400", &m), BP_E_PARSE);
  EXPECT_EQ(m.seq, 0);
  // keywords are upper case; unknown keywords are parse errors
  EXPECT_EQ(parse("pick 1 1 0 0 500 0 1 0 0 0 0 1 -400", &m), BP_E_PARSE);
  EXPECT_EQ(parse("MOVE 1", &m), BP_E_PARSE);
  EXPECT_EQ(parse("", &m), BP_E_PARSE);
  EXPECT_EQ(parse("   ", &m), BP_E_PARSE);
}

TEST(MpParser, NonAsciiNulAndLength) {
  BP_MSG m;
  std::string utf8 = "PICK 5 1 0 0 500 0 1 0 0 0 0 1 -400 \xC2\xB5";
  EXPECT_EQ(parse(utf8, &m), BP_E_PARSE);
  std::string with_nul = kIdentityPick;
  with_nul[6] = '\0';  // "PICK 7\0..." : embedded NUL anywhere is refused
  EXPECT_EQ(parse(with_nul, &m), BP_E_PARSE);
  std::string nul_end = std::string(kIdentityPick) + std::string(1, '\0');
  EXPECT_EQ(parse(nul_end, &m), BP_E_PARSE);
  EXPECT_EQ(parse("HEARTBEAT 1\x7f", &m), BP_E_PARSE);
  EXPECT_EQ(parse("HEARTBEAT\x01 1", &m), BP_E_PARSE);

  std::string longest = std::string(kIdentityPick);
  longest += std::string(BP_MAX_LINE - longest.size(), ' ');
  ASSERT_EQ(longest.size(), static_cast<size_t>(BP_MAX_LINE));
  EXPECT_EQ(parse(longest, &m), BP_OK);
  EXPECT_EQ(parse(longest + "\r", &m), BP_OK);  // the CR does not count
  EXPECT_EQ(parse(longest + " ", &m), BP_E_TOO_LONG);
}

TEST(MpParser, ThesisLines) {
  BP_MSG m;
  ASSERT_EQ(parse("-0.693440,-0.633349,0.343557,647.683288574,-0.715602,0.661083,-0.225637,"
                  "-0.545234680,-0.084212,-0.402307,-0.911632,-444.563415527",
                  &m),
            BP_OK);
  EXPECT_EQ(m.type, BP_MSG_THESIS);
  EXPECT_EQ(m.seq, 0);
  EXPECT_DOUBLE_EQ(m.m[3], 647.683288574);
  EXPECT_DOUBLE_EQ(m.m[11], -444.563415527);
  EXPECT_EQ(parse("1, 0, 0, 500, 0, 1, 0, 0, 0, 0, 1, -400", &m), BP_OK);
  const char* bad[] = {",1,0,0,500,0,1,0,0,0,0,1,-400", "1,,0,0,500,0,1,0,0,0,0,1",
                       "1,0,0,500,0,1,0,0,0,0,1,-400,", "1,0,0,500,0,1,0,0,0,0,1",
                       "1,0,0,500,0,1,0,0,0,0,1,-400,7", "1,0,0,500;0,1,0,0,0,0,1,-400",
                       "1 0,0,500,0,1,0,0,0,0,1,-400", "1,0,0,5 00,0,1,0,0,0,0,1,-400"};
  for (const char* s : bad) EXPECT_EQ(parse(s, &m), BP_E_PARSE) << s;
  EXPECT_EQ(parse("1,0,0,nan,0,1,0,0,0,0,1,-400", &m), BP_E_NAN);
  EXPECT_EQ(parse("1,0,0,1e999,0,1,0,0,0,0,1,-400", &m), BP_E_NAN);
}

TEST(MpParser, HelloStatusHeartbeat) {
  BP_MSG m;
  ASSERT_EQ(parse("HELLO 1 1", &m), BP_OK);
  EXPECT_EQ(m.type, BP_MSG_HELLO);
  EXPECT_EQ(m.version, 1);
  EXPECT_STREQ(m.session, "");
  ASSERT_EQ(parse("HELLO 2 1 pc-2026.12.13_a", &m), BP_OK);
  EXPECT_STREQ(m.session, "pc-2026.12.13_a");
  EXPECT_EQ(parse("HELLO 2 1 12345678901234567", &m), BP_E_PARSE);  // 17 > 16 chars
  EXPECT_EQ(parse("HELLO 2 1 a/b", &m), BP_E_PARSE);
  EXPECT_EQ(parse("HELLO 2 v1", &m), BP_E_PARSE);
  EXPECT_EQ(m.seq, 2);
  ASSERT_EQ(parse("HELLO 3 7", &m), BP_OK);  // version check is the session's job
  EXPECT_EQ(m.version, 7);
  const std::string mac(64, 'a');
  ASSERT_EQ(parse("HELLO 4 2 pcA " + mac, &m), BP_OK);
  EXPECT_STREQ(m.mac, mac.c_str());
  EXPECT_EQ(parse("HELLO 4 2 pcA " + mac.substr(1), &m), BP_E_PARSE);         // 63 digits
  EXPECT_EQ(parse("HELLO 4 2 pcA " + std::string(64, 'A'), &m), BP_E_PARSE);  // upper case
  EXPECT_EQ(parse("HELLO 4 2 pcA " + mac + " x", &m), BP_E_PARSE);
  ASSERT_EQ(parse("JOURNAL 5 17", &m), BP_OK);
  EXPECT_EQ(m.type, BP_MSG_JOURNAL);
  EXPECT_EQ(m.target, 17);
  EXPECT_EQ(parse("JOURNAL 5", &m), BP_E_PARSE);
  EXPECT_EQ(parse("JOURNAL 5 0", &m), BP_E_PARSE);
  ASSERT_EQ(parse("STATUS 4", &m), BP_OK);
  EXPECT_EQ(m.type, BP_MSG_STATUS);
  EXPECT_EQ(m.seq, 4);
  ASSERT_EQ(parse("HEARTBEAT", &m), BP_OK);
  EXPECT_EQ(m.type, BP_MSG_HEARTBEAT);
  EXPECT_EQ(m.seq, 0);
  ASSERT_EQ(parse("HEARTBEAT 0", &m), BP_OK);
  EXPECT_EQ(parse("HEARTBEAT 5 6", &m), BP_E_PARSE);
  EXPECT_EQ(parse("STATUS x", &m), BP_E_PARSE);
}

TEST(MpParser, ReasonTextsMatchProtocol) {
  EXPECT_STREQ(bpReasonText(BP_E_PARSE), "parse");
  EXPECT_STREQ(bpReasonText(BP_E_TOO_LONG), "too_long");
  EXPECT_STREQ(bpReasonText(BP_E_NAN), "nan");
  EXPECT_STREQ(bpReasonText(BP_E_NOT_ORTHONORMAL), "not_orthonormal");
  EXPECT_STREQ(bpReasonText(BP_E_WORKSPACE), "workspace");
  EXPECT_STREQ(bpReasonText(BP_E_PVAR_WRITE), "pvar_write");
  EXPECT_STREQ(bpReasonText(BP_E_BUSY), "busy");
  EXPECT_STREQ(bpReasonText(BP_E_VERSION), "version");
  EXPECT_STREQ(bpReasonText(BP_E_REG_READ), "reg_read");
}

}  // namespace
