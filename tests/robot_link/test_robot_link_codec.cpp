// Pure parts of robot_link/: HSES codec byte-exact against docs/yaskawa.md (cross-checked with
// the simulator's C codec), robot units, the line protocol formatter/parser (cross-checked with
// the controller's parser), the PC pose check, the config description and the factory.
#include <gtest/gtest.h>

#include <clocale>
#include <random>

#include "core/config_io.hpp"
#include "core/pose.hpp"
#include "robot_link/hses_codec.hpp"
#include "robot_link/line_protocol.hpp"
#include "robot_link/pose_check.hpp"
#include "robot_link/robot_link.hpp"

extern "C" {
#include "bp_parser.h"
#include "hses.h"
#include "mp_host.h"
}

namespace {

using namespace binpick;
using Bytes = std::vector<std::uint8_t>;

Eigen::Isometry3d fromRows(const double m[12]) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = m[4 * r + c];
    T.translation()[r] = m[4 * r + 3];
  }
  return T;
}

// ------------------------------------------------------------------------------ HSES codec

TEST(HsesCodec, RequestHeaderIsByteExact) {
  hses::Request r;
  r.req_id = 0x5A;
  r.command = hses::kCmdBVar;
  r.instance = 0x010A;
  r.attribute = 1;
  r.service = hses::kSvcSetSingle;
  r.data = {0x01};
  const Bytes want = {'Y',  'E',  'R',  'C',  0x20, 0x00, 0x01, 0x00,  // magic, header 32, data 1
                      0x03, 0x01, 0x00, 0x5A,                          // reserve 3, robot, req, id
                      0x00, 0x00, 0x00, 0x00,                          // block 0
                      '9',  '9',  '9',  '9',  '9',  '9',  '9',  '9',
                      0x7A, 0x00, 0x0A, 0x01,  // command, instance (LE)
                      0x01, 0x10, 0x00, 0x00,  // attribute, service, padding
                      0x01};
  EXPECT_EQ(hses::encodeRequest(r), want);
  std::uint8_t c[64];
  const std::size_t n =
      hses_encode_request(c, sizeof(c), 1, 0x5A, 0x7A, 0x010A, 1, 0x10, r.data.data(), 1);
  EXPECT_EQ(Bytes(c, c + n), want);
  r.data.assign(hses::kMaxData + 1, 0);
  EXPECT_TRUE(hses::encodeRequest(r).empty());
}

TEST(HsesCodec, PositionWriteMatchesTheSimulatorsEncoder) {
  hses::Position p;
  p.type = hses::kRobot;
  p.figure = 4;
  p.tool = 1;
  p.user = 2;
  p.axis = {647683, -545, -444563, -1561878, 48306, -1340989, 7, -8};
  const auto block = hses::encodePosition(p);
  EXPECT_EQ(block[0], 17);     // type at 0
  EXPECT_EQ(block[4], 4);      // figure at 4
  EXPECT_EQ(block[8], 1);      // tool at 8
  EXPECT_EQ(block[12], 2);     // user frame at 12
  EXPECT_EQ(block[20], 0x03);  // X = 647683 = 0x0009E203, little-endian at 20
  EXPECT_EQ(block[21], 0xE2);
  EXPECT_EQ(block[22], 0x09);
  EXPECT_EQ(block[23], 0x00);
  EXPECT_EQ(block[24], 0xDF);  // Y = -545 = 0xFFFFFDDF
  EXPECT_EQ(block[27], 0xFF);
  hses_position cp{17, 4, 1, 2, 0, {647683, -545, -444563, -1561878, 48306, -1340989, 7, -8}};
  std::uint8_t want[HSES_POS_BLOCK_SIZE];
  hses_encode_position(want, &cp);
  EXPECT_EQ(Bytes(block.begin(), block.end()), Bytes(want, want + sizeof(want)));
  hses::Position back;
  ASSERT_TRUE(hses::decodePosition(block.data(), block.size(), back));
  EXPECT_EQ(back, p);
  EXPECT_FALSE(hses::decodePosition(block.data(), 51, back));

  hses::Request r;
  r.command = hses::kCmdPVar;
  r.instance = 501;
  r.service = hses::kSvcSetAll;
  r.data.assign(block.begin(), block.end());
  const Bytes pkt = hses::encodeRequest(r);
  ASSERT_EQ(pkt.size(), 32u + 52u);
  EXPECT_EQ(pkt[6], 52);     // data size
  EXPECT_EQ(pkt[24], 0x7F);  // command
  EXPECT_EQ(pkt[26] | pkt[27] << 8, 501);
  EXPECT_EQ(pkt[29], 0x02);  // set all
  hses_request decoded;
  ASSERT_EQ(hses_decode_request(pkt.data(), pkt.size(), &decoded), 0);
  EXPECT_EQ(decoded.command, 0x7F);
  EXPECT_EQ(decoded.instance, 501);
  EXPECT_EQ(decoded.data_size, 52);
}

TEST(HsesCodec, AnswersWithAndWithoutErrorStatus) {
  hses_request rq{};
  rq.division = 1;
  rq.req_id = 9;
  rq.service = 0x0E;
  std::uint8_t buf[64];
  const std::uint8_t one = 3;
  std::size_t n = hses_encode_answer(buf, sizeof(buf), &rq, 0, 0, &one, 1);
  hses::Answer a;
  ASSERT_EQ(hses::decodeAnswer(buf, n, a), hses::DecodeError::None);
  EXPECT_EQ(a.req_id, 9);
  EXPECT_EQ(a.ack, 1);
  EXPECT_EQ(a.block, 0x80000000u);
  EXPECT_EQ(a.service, 0x8E);
  EXPECT_EQ(a.status, 0);
  EXPECT_EQ(a.data, Bytes{3});
  n = hses_encode_answer(buf, sizeof(buf), &rq, 0x1F, 0xB001, nullptr, 0);
  // bytes 24..31 of an error answer, per docs/yaskawa.md "Answer header"
  EXPECT_EQ(Bytes(buf + 24, buf + 32), (Bytes{0x8E, 0x1F, 0x01, 0x00, 0x01, 0xB0, 0x00, 0x00}));
  ASSERT_EQ(hses::decodeAnswer(buf, n, a), hses::DecodeError::None);
  EXPECT_EQ(a.status, 0x1F);
  EXPECT_EQ(a.added_size, 1);
  EXPECT_EQ(a.added_status, 0xB001);
  EXPECT_TRUE(a.data.empty());
  // malformed
  EXPECT_EQ(hses::decodeAnswer(buf, 31, a), hses::DecodeError::Short);
  EXPECT_EQ(hses::decodeAnswer(buf, n + 1, a), hses::DecodeError::DataSize);
  Bytes bad(buf, buf + n);
  bad[0] = 'X';
  EXPECT_EQ(hses::decodeAnswer(bad.data(), bad.size(), a), hses::DecodeError::Magic);
  bad = Bytes(buf, buf + n);
  bad[4] = 0x21;
  EXPECT_EQ(hses::decodeAnswer(bad.data(), bad.size(), a), hses::DecodeError::HeaderSize);
  const Bytes req = hses::encodeRequest(hses::Request{});
  EXPECT_EQ(hses::decodeAnswer(req.data(), req.size(), a), hses::DecodeError::NotAnswer);
  // random bytes never crash the decoder
  std::mt19937 rng(5);
  for (int k = 0; k < 20000; ++k) {
    Bytes junk(rng() % 80);
    for (auto& b : junk) b = static_cast<std::uint8_t>(rng());
    if (junk.size() >= 8 && (k & 1)) {
      std::memcpy(junk.data(), "YERC\x20\x00", 6);
      junk[6] = static_cast<std::uint8_t>(junk.size() - 32);
      junk[7] = 0;
    }
    (void)hses::decodeAnswer(junk.data(), junk.size(), a);
  }
}

TEST(HsesCodec, StatusAndAlarmBlocks) {
  hses::Status s;
  ASSERT_TRUE(hses::decodeStatus({0xCC, 0, 0, 0, 0x50, 0, 0, 0}, s));
  EXPECT_TRUE(s.running());
  EXPECT_TRUE(s.play());
  EXPECT_TRUE(s.remote());
  EXPECT_TRUE(s.alarm());
  EXPECT_TRUE(s.servo_on());
  EXPECT_FALSE(hses::decodeStatus({1, 2, 3}, s));
  Bytes blk(60, 0);
  blk[0] = 0x50;  // 4400 = 0x1130
  blk[0] = 0x30;
  blk[1] = 0x11;
  blk[4] = 1;
  std::memcpy(blk.data() + 12, "2026/01/01 00:00", 16);
  std::memcpy(blk.data() + 28, "SIM TARGET", 10);
  hses::Alarm al;
  ASSERT_TRUE(hses::decodeAlarm(blk, al));
  EXPECT_EQ(al.code, 4400u);
  EXPECT_EQ(al.data, 1u);
  EXPECT_EQ(al.time, "2026/01/01 00:00");
  EXPECT_EQ(al.name, "SIM TARGET");
}

// ------------------------------------------------------------------------------ robot units

TEST(HsesUnits, ThesisVectors) {
  // P500 as printed by the thesis' controller (docs/yaskawa.md "Reference vectors"): matches to
  // every printed digit
  const double p500[12] = {-0.173616, -0.984814, 0.000089,  513.422,   -0.984814, 0.173616,
                           0.000022,  -147.647,  -0.000037, -0.000084, -1.000000, -445.163};
  hses::Position p;
  ASSERT_TRUE(hses::poseToPosition(fromRows(p500), p));
  const std::array<int, 6> want500 = {513422, -147647, -445163, -1799952, 21, -999981};
  for (int k = 0; k < 3; ++k) EXPECT_EQ(p.axis[k], want500[k]) << k;
  for (int k = 3; k < 6; ++k) EXPECT_NEAR(p.axis[k], want500[k], 20) << k;  // 6 printed digits
  // the pick (orthonormal to ~1e-5): compare the matrices within 1e-4
  const double pick[12] = {-0.693440, -0.633349, 0.343557,  647.683288574,
                           -0.715602, 0.661083,  -0.225637, -0.545234680,
                           -0.084212, -0.402307, -0.911632, -444.563415527};
  hses::Position q;
  q.axis = {647683, -545, -444563, -1561878, 48306, -1340989, 0, 0};
  const Eigen::Isometry3d T = hses::positionToPose(q);
  const Eigen::Isometry3d W = fromRows(pick);
  EXPECT_LT((T.linear() - W.linear()).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_LT((T.translation() - W.translation()).norm(), 1e-3);
  ASSERT_TRUE(hses::poseToPosition(W, q));
  EXPECT_EQ(q.axis[0], 647683);
  EXPECT_EQ(q.axis[1], -545);
  EXPECT_EQ(q.axis[2], -444563);
  const Eigen::Isometry3d back = hses::positionToPose(q);
  EXPECT_LT((back.linear() - W.linear()).cwiseAbs().maxCoeff(), 1e-4);
}

TEST(HsesUnits, SameAsTheControllersZyxConversion) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < 500; ++k) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::Quaterniond(Eigen::Vector4d(u(rng), u(rng), u(rng), u(rng)).normalized())
                     .toRotationMatrix();
    T.translation() = Eigen::Vector3d(u(rng), u(rng), u(rng)) * 900.0;
    hses::Position p;
    ASSERT_TRUE(hses::poseToPosition(T, p));
    MP_FRAME f;
    f.nx = T(0, 0);
    f.ox = T(0, 1);
    f.ax = T(0, 2);
    f.px = T(0, 3) * 1000.0;
    f.ny = T(1, 0);
    f.oy = T(1, 1);
    f.ay = T(1, 2);
    f.py = T(1, 3) * 1000.0;
    f.nz = T(2, 0);
    f.oz = T(2, 1);
    f.az = T(2, 2);
    f.pz = T(2, 3) * 1000.0;
    MP_COORD c{};
    ASSERT_EQ(mpFrameToZYXeuler(&f, &c), 0);
    const long want[6] = {c.x, c.y, c.z, c.rx, c.ry, c.rz};
    for (int a = 0; a < 6; ++a) ASSERT_EQ(p.axis[a], want[a]) << "sample " << k << " axis " << a;
    const Eigen::Isometry3d back = hses::positionToPose(p);
    EXPECT_LT((back.linear() - T.linear()).cwiseAbs().maxCoeff(), 1e-5);
  }
  hses::Position p;
  Eigen::Isometry3d far = Eigen::Isometry3d::Identity();
  far.translation().x() = 3e6;  // 3 km does not fit the i32 in um
  EXPECT_FALSE(hses::poseToPosition(far, p));
}

// At and near Ry = +-90 deg the decomposition is ill-conditioned and a convention decides which of
// Rx and Rz carries the rotation about the vertical. The pose `binpick pose` prints
// (poseToPVar), the one the cell writes over HSES (poseToPosition) and the controller's own
// (mpFrameToZYXeuler, motoplus/host) must be the same position variable.
TEST(HsesUnits, GimbalLockIsOneRuleOnThePcAndTheController) {
  int at_lock = 0;
  for (const double ry_deg : {90.0, -90.0, 89.99999, -89.99999, 89.9999, -89.9999, 89.99, -89.99}) {
    for (const double rx_deg : {0.0, 35.0, -120.0, 179.0}) {
      for (const double rz_deg : {0.0, 12.5, -75.0, 160.0}) {
        Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
        T.linear() = zyxToRotation(Eigen::Vector3d(deg2rad(rx_deg), deg2rad(ry_deg), deg2rad(rz_deg)));
        T.translation() = Eigen::Vector3d(512.25, -147.5, 445.125);
        const PVar pc = poseToPVar(T);
        hses::Position wire;
        ASSERT_TRUE(hses::poseToPosition(T, wire));
        MP_FRAME f;
        f.nx = T(0, 0), f.ox = T(0, 1), f.ax = T(0, 2), f.px = T(0, 3) * 1000.0;
        f.ny = T(1, 0), f.oy = T(1, 1), f.ay = T(1, 2), f.py = T(1, 3) * 1000.0;
        f.nz = T(2, 0), f.oz = T(2, 1), f.az = T(2, 2), f.pz = T(2, 3) * 1000.0;
        MP_COORD c{};
        ASSERT_EQ(mpFrameToZYXeuler(&f, &c), 0);
        const std::int32_t mine[6] = {pc.x, pc.y, pc.z, pc.rx, pc.ry, pc.rz};
        const long theirs[6] = {c.x, c.y, c.z, c.rx, c.ry, c.rz};
        for (int a = 0; a < 6; ++a) {
          EXPECT_EQ(wire.axis[a], mine[a]) << "HSES vs binpick pose, Ry " << ry_deg << " axis " << a;
          // The SVD projection of poseToPVar may move a value across a rounding boundary.
          EXPECT_LE(std::abs(theirs[a] - mine[a]), 1)
              << "controller vs PC, Ry " << ry_deg << " Rx " << rx_deg << " Rz " << rz_deg
              << " axis " << a;
        }
        if (pc.rx == 0 && std::abs(std::abs(ry_deg) - 90.0) < 1e-9) ++at_lock;
        // Whatever the split, the position variable is the same frame.
        EXPECT_LT(rotationDistance(T, pvarToPose(pc)), deg2rad(2e-4)) << "Ry " << ry_deg;
        MP_FRAME g;
        MP_COORD back{c};
        ASSERT_EQ(mpZYXeulerToFrame(&back, &g), 0);
        EXPECT_LT(std::abs(g.oy - T(1, 1)) + std::abs(g.ox - T(0, 1)) + std::abs(g.nz - T(2, 0)), 1e-5);
      }
    }
  }
  EXPECT_EQ(at_lock, 2 * 4 * 4) << "at Ry = +-90 deg every decomposition puts the rotation in Rz";
}

// ------------------------------------------------------------------------------ line protocol

TEST(LineProtocol, PickIsFormattedInTheThesisOrderAndParsesOnTheController) {
  const double pick[12] = {-0.693440, -0.633349, 0.343557,  647.683288574,
                           -0.715602, 0.661083,  -0.225637, -0.545234680,
                           -0.084212, -0.402307, -0.911632, -444.563415527};
  std::setlocale(LC_ALL, "de_DE.UTF-8");  // a decimal comma locale, if installed
  const std::string s = line::formatPick(2, fromRows(pick), 80);
  std::setlocale(LC_ALL, "C");
  EXPECT_EQ(s,
            "PICK 2 -0.693440000 -0.633349000 0.343557000 647.683289 -0.715602000 "
            "0.661083000 -0.225637000 -0.545235 -0.084212000 -0.402307000 -0.911632000 "
            "-444.563416 80.000000\n");  // rotation 9 decimals, mm 6 (PROTOCOL.md section 7)
  BP_MSG m;
  ASSERT_EQ(bpParseLine(s.c_str(), static_cast<int>(s.size() - 1), &m), BP_OK);
  EXPECT_EQ(m.type, BP_MSG_PICK);
  EXPECT_EQ(m.seq, 2);
  for (int k = 0; k < 12; ++k) EXPECT_NEAR(m.m[k], pick[k], k % 4 == 3 ? 5e-7 : 1e-9) << k;
  EXPECT_TRUE(m.hasApproach);
  EXPECT_DOUBLE_EQ(m.approach, 80.0);
  // the worst case still fits the controller's line limit
  Eigen::Isometry3d big = Eigen::Isometry3d::Identity();
  big.linear() = -Eigen::Matrix3d::Identity();
  big.translation() = Eigen::Vector3d::Constant(-999999.999999);
  const std::string b = line::formatPick(999999999, big, 500);
  EXPECT_LE(b.size() - 1, line::kMaxLine);
  ASSERT_EQ(bpParseLine(b.c_str(), static_cast<int>(b.size() - 1), &m), BP_OK);
  const std::string mac = line::helloMac("a-secret-of-16-bytes", std::string(32, '0'), "pc-1");
  EXPECT_EQ(mac.size(), 64u);
  const std::string hello = line::formatHello(1, "pc-1", mac);
  EXPECT_EQ(hello, "HELLO 1 2 pc-1 " + mac + "\n");
  ASSERT_EQ(bpParseLine(hello.c_str(), static_cast<int>(hello.size() - 1), &m), BP_OK);
  EXPECT_EQ(m.version, 2);
  EXPECT_STREQ(m.mac, mac.c_str());
  const std::string journal = line::formatJournal(3, 42);
  EXPECT_EQ(journal, "JOURNAL 3 42\n");
  ASSERT_EQ(bpParseLine(journal.c_str(), static_cast<int>(journal.size() - 1), &m), BP_OK);
  EXPECT_EQ(m.target, 42);
  EXPECT_EQ(line::formatHeartbeat(7), "HEARTBEAT 7\n");
  EXPECT_EQ(line::formatStatus(8), "STATUS 8\n");
  EXPECT_TRUE(line::validSession("pc-20261213T1200"));
  EXPECT_FALSE(line::validSession("pc-20261213T12000"));  // 17
  EXPECT_FALSE(line::validSession("pc 1"));
  EXPECT_FALSE(line::validSession(""));
}

TEST(LineProtocol, ControllerLinesParseStrictly) {
  using line::MsgType;
  auto p = line::parseControllerLine("ACK 12 P501");
  ASSERT_TRUE(p);
  EXPECT_EQ(p->type, MsgType::Ack);
  EXPECT_EQ(p->seq, 12u);
  p = line::parseControllerLine("NAK 3 not_orthonormal\r");
  ASSERT_TRUE(p);
  EXPECT_EQ(p->type, MsgType::Nak);
  EXPECT_EQ(p->text, "not_orthonormal");
  p = line::parseControllerLine("STATUS 6 pending=3 active=0 queued=2");
  ASSERT_TRUE(p);
  EXPECT_EQ(p->pending, 3u);
  EXPECT_EQ(p->queued, 2u);
  p = line::parseControllerLine("HELLO 0 2 binpick-fs100");
  ASSERT_TRUE(p);
  EXPECT_EQ(p->version, 2);
  p = line::parseControllerLine("CHALLENGE 0 00112233445566778899aabbccddeeff");
  ASSERT_TRUE(p && p->type == MsgType::Challenge);
  EXPECT_EQ(p->text, "00112233445566778899aabbccddeeff");
  p = line::parseControllerLine("JOURNAL 5 17 failed vacuum");
  ASSERT_TRUE(p && p->type == MsgType::Journal && p->pick_seq == 17 && p->text == "failed" &&
              p->reason == "vacuum");
  p = line::parseControllerLine("JOURNAL 6 17 placed");
  ASSERT_TRUE(p && p->type == MsgType::Journal && p->text == "placed" && p->reason.empty());
  p = line::parseControllerLine("FAILED 4 vacuum");
  ASSERT_TRUE(p && p->type == MsgType::Failed && p->text == "vacuum");
  p = line::parseControllerLine("  PLACED\t2 ");
  ASSERT_TRUE(p && p->type == MsgType::Placed && p->seq == 2);
  p = line::parseControllerLine(
      "POSE 0 P500 -0.173616 -0.984814 0.000089 513.422 -0.984814 0.173616 0.000022 -147.647 "
      "-0.000037 -0.000084 -1.000000 -445.163");
  ASSERT_TRUE(p && p->type == MsgType::Pose);
  EXPECT_DOUBLE_EQ(p->pose[3], 513.422);
  for (const char* bad : {"",
                          "ACK",
                          "ack 1 P501",
                          "ACK 1",
                          "ACK 1 P501 x",
                          "ACK -1 P501",
                          "ACK 1234567890 P501",
                          "ACK 1x P501",
                          "ACK 1 501",
                          "NAK 1",
                          "NAK 1 a b",
                          "PICKED",
                          "PICKED 1 2",
                          "CLEAR 0x1",
                          "STATUS 1 pending=1 active=0",
                          "STATUS 1 pending=a active=0 queued=0",
                          "HELLO 0 x binpick",
                          "HELLO 0 1",
                          "CHALLENGE 0 00112233445566778899AABBCCDDEEFF",
                          "CHALLENGE 0 0011",
                          "CHALLENGE 1 00112233445566778899aabbccddeeff",
                          "JOURNAL 5 0 placed",
                          "JOURNAL 5 17",
                          "JOURNAL 5 17 failed a b",
                          "HEARTBEAT",
                          "FOO 1",
                          "POSE 0 P500 1 2 3",
                          "POSE 0 P500 nan 0 0 0 0 0 0 0 0 0 0 0",
                          "POSE 0 P500 1,5 0 0 0 0 0 0 0 0 0 0 0",
                          "ACK 1 P\xc3\xa9"}) {
    EXPECT_FALSE(line::parseControllerLine(bad)) << '"' << bad << '"';
  }
  EXPECT_FALSE(line::parseControllerLine(std::string("ACK 1\0 P501", 11)));
  EXPECT_FALSE(line::parseControllerLine("NAK 0 " + std::string(300, 'a')));
  std::mt19937 rng(3);
  for (int k = 0; k < 20000; ++k) {  // random input never crashes
    std::string r(rng() % 300, ' ');
    for (auto& c : r) c = static_cast<char>(rng() % 256);
    (void)line::parseControllerLine(r);
  }
}

// ------------------------------------------------------------------------------ pose check

TEST(PoseCheck, RefusesWhatTheControllerWouldRefuse) {
  PoseLimits lim;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  T.translation() = Eigen::Vector3d(600, 100, -400);
  EXPECT_EQ(checkPickPose(T, 100, lim), "");
  EXPECT_TRUE(approachPose(T, 100).translation().isApprox(Eigen::Vector3d(600, 100, -300)));
  Eigen::Isometry3d bad = T;
  bad.translation().x() = 1500.001;
  EXPECT_EQ(checkPickPose(bad, 100, lim).rfind("workspace", 0), 0u);
  bad = T;
  bad.translation().z() = 450;  // approach point at 550 is above the box
  EXPECT_EQ(checkPickPose(bad, 100, lim).rfind("workspace: approach", 0), 0u);
  bad = T;
  bad.linear()(0, 1) = 2e-4;
  EXPECT_EQ(checkPickPose(bad, 100, lim).rfind("not_orthonormal", 0), 0u);
  bad = T;
  bad.linear().col(0) *= -1.0;  // a reflection
  EXPECT_EQ(checkPickPose(bad, 100, lim).rfind("not_orthonormal", 0), 0u);
  bad = T;
  bad.linear()(1, 1) = std::numeric_limits<double>::infinity();
  EXPECT_EQ(checkPickPose(bad, 100, lim).rfind("nan", 0), 0u);
  EXPECT_EQ(checkPickPose(T, std::nan(""), lim).rfind("nan", 0), 0u);
  EXPECT_EQ(checkPickPose(T, -1, lim).rfind("approach", 0), 0u);
  EXPECT_EQ(checkPickPose(T, 501, lim).rfind("approach", 0), 0u);
  bad = T;
  bad.linear() = (Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()) * T.linear()).eval();
  bad.linear()(0, 0) += 1e-5;  // an ICP result: orthonormal to ~1e-5 passes
  EXPECT_EQ(checkPickPose(bad, 100, lim), "");
}

// ------------------------------------------------------------------------------ config

TEST(RobotLinkConfig, LoadsFromYamlAndRejectsUnknownKeys) {
  const auto c = loadConfigString<RobotLinkConfig>(
      "kind: hses\nhost: 10.0.0.2\nport: 10041\napproach_mm: 60\n"
      "workspace_min_mm: [100, -500, -700]\nmax_approach_mm: 300\n"
      "motoplus: {heartbeat_ms: 50, session: cell-a}\nhses: {retries: 5, p_pick: 601}\n");
  EXPECT_EQ(c.kind, "hses");
  EXPECT_EQ(c.host, "10.0.0.2");
  EXPECT_EQ(c.port, 10041);
  EXPECT_EQ(c.approach_mm, 60.0);
  EXPECT_EQ(c.limits.workspace_min_mm, Eigen::Vector3d(100, -500, -700));
  EXPECT_EQ(c.limits.workspace_max_mm, Eigen::Vector3d(1500, 1000, 500));  // default kept
  EXPECT_EQ(c.limits.max_approach_mm, 300.0);
  EXPECT_EQ(c.motoplus.heartbeat_ms, 50);
  EXPECT_EQ(c.motoplus.session, "cell-a");
  EXPECT_EQ(c.hses.retries, 5);
  EXPECT_EQ(c.hses.p_pick, 601);
  EXPECT_THROW(loadConfigString<RobotLinkConfig>("hses: {retry: 5}\n"), ConfigError);
  EXPECT_THROW(loadConfigString<RobotLinkConfig>("prot: 1\n"), ConfigError);
  std::ostringstream os;
  YamlWriter w(os);
  RobotLinkConfig d;
  d.kind = "hses";  // kind motoplus needs a secret_file, which a dump of defaults has not
  describe(w, d);
  const auto again = loadConfigString<RobotLinkConfig>(os.str());  // the dump loads back
  EXPECT_EQ(again.motoplus.heartbeat_timeout_ms, d.motoplus.heartbeat_timeout_ms);
  EXPECT_NE(os.str().find("heartbeat_timeout_ms: 1500"), std::string::npos) << os.str();
}

TEST(RobotLinkFactory, KindsAndEventNames) {
  RobotLinkConfig c;
  c.kind = "robot9000";
  EXPECT_THROW(makeRobotLink(c), std::invalid_argument);
  EXPECT_STREQ(toString(RobotEventKind::Accepted), "accepted");
  EXPECT_STREQ(toString(RobotEventKind::Disconnected), "disconnected");
  EXPECT_STREQ(toString(RobotEventKind::Placed), "placed");
}

}  // namespace
