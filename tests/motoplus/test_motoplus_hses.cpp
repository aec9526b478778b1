// HSES packets of the controller simulator (tools/controller_sim/hses.c), byte-exact against
// the layouts of docs/yaskawa.md "HSES: the High Speed Ethernet Server".
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstring>
#include <vector>

#include "sim_controller.hpp"

extern "C" {
#include "hses.h"
#include "mp_host.h"
}

namespace {

using Bytes = std::vector<std::uint8_t>;

void le16(Bytes& b, unsigned v) {
  b.push_back(v & 0xFF);
  b.push_back((v >> 8) & 0xFF);
}
void le32(Bytes& b, std::uint32_t v) {
  for (int k = 0; k < 4; ++k) b.push_back((v >> (8 * k)) & 0xFF);
}
void ascii(Bytes& b, const char* s) {
  while (*s) b.push_back(static_cast<std::uint8_t>(*s++));
}

// The 32-byte request header exactly as docs/yaskawa.md "Request header" lists its fields.
Bytes request_header(unsigned data_size, unsigned req_id, unsigned cmd, unsigned inst,
                     unsigned attr, unsigned svc) {
  Bytes b;
  ascii(b, "YERC");
  le16(b, 0x20);
  le16(b, data_size);
  b.push_back(3);       // reserve
  b.push_back(1);       // division: robot
  b.push_back(0);       // ack: request
  b.push_back(req_id);  // request id
  le32(b, 0);           // block number
  ascii(b, "99999999");
  le16(b, cmd);
  le16(b, inst);
  b.push_back(attr);
  b.push_back(svc);
  le16(b, 0);
  return b;
}

// The 32-byte answer header: first 24 bytes like the request (ack 1, block 0x80000000), then
// service + 0x80, status, added status size, pad, added status, pad.
Bytes answer_header(unsigned data_size, unsigned req_id, unsigned svc, unsigned status,
                    unsigned added_size, unsigned added) {
  Bytes b;
  ascii(b, "YERC");
  le16(b, 0x20);
  le16(b, data_size);
  b.push_back(3);
  b.push_back(1);
  b.push_back(1);
  b.push_back(req_id);
  le32(b, 0x80000000u);
  ascii(b, "99999999");
  b.push_back(svc + 0x80);
  b.push_back(status);
  b.push_back(added_size);
  b.push_back(0);
  le16(b, added);
  le16(b, 0);
  return b;
}

Bytes handle(const Bytes& req) {
  std::uint8_t ans[HSES_MAX_PACKET];
  std::size_t n = hses_handle(req.data(), req.size(), ans, sizeof(ans));
  return Bytes(ans, ans + n);
}

Bytes head(const Bytes& b) { return Bytes(b.begin(), b.begin() + std::min<size_t>(32, b.size())); }

class MpHses : public ::testing::Test {
 protected:
  void SetUp() override {
    mpHostReset();
    binpick::sim::seed_controller_state();
  }
};

TEST_F(MpHses, RequestHeaderByteExact) {
  std::uint8_t pos[HSES_POS_BLOCK_SIZE] = {};
  std::uint8_t out[HSES_MAX_PACKET];
  std::size_t n = hses_encode_request(out, sizeof(out), 1, 0x42, 0x7F, 501, 0, 0x02, pos, 52);
  ASSERT_EQ(n, 84u);
  Bytes want = request_header(52, 0x42, 0x7F, 501, 0, 0x02);
  want.insert(want.end(), pos, pos + 52);
  EXPECT_EQ(Bytes(out, out + n), want);
  // a few bytes spelled out: data size 0x34, instance 501 = 0x01F5, service 0x02
  EXPECT_EQ(out[6], 0x34);
  EXPECT_EQ(out[26], 0xF5);
  EXPECT_EQ(out[27], 0x01);
  EXPECT_EQ(out[29], 0x02);
  EXPECT_EQ(hses_encode_request(out, sizeof(out), 1, 0, 0x7F, 1, 0, 2, pos, 480), 0u);
}

TEST_F(MpHses, PositionBlockByteExact) {
  hses_position p{};
  p.type = HSES_POS_ROBOT;
  p.figure = 4;
  p.tool = 1;
  p.user = 2;
  p.ext_figure = 0;
  const std::int32_t ax[8] = {513422, -147647, -445163, -1799952, 21, -999981, 0, 0};
  std::memcpy(p.axis, ax, sizeof(ax));
  std::uint8_t blk[HSES_POS_BLOCK_SIZE];
  hses_encode_position(blk, &p);
  Bytes want;
  le32(want, 17);
  le32(want, 4);
  le32(want, 1);
  le32(want, 2);
  le32(want, 0);
  for (std::int32_t v : ax) le32(want, static_cast<std::uint32_t>(v));
  ASSERT_EQ(want.size(), 52u);
  EXPECT_EQ(Bytes(blk, blk + 52), want);
  // X = 513422 = 0x0007D58E, Y = -147647 = 0xFFFDBF41, little-endian
  const std::uint8_t x[4] = {0x8E, 0xD5, 0x07, 0x00}, y[4] = {0x41, 0xBF, 0xFD, 0xFF};
  EXPECT_EQ(std::memcmp(blk + 20, x, 4), 0);
  EXPECT_EQ(std::memcmp(blk + 24, y, 4), 0);
  hses_position back{};
  hses_decode_position(blk, &back);
  EXPECT_EQ(back.type, 17u);
  EXPECT_EQ(back.axis[3], -1799952);
}

TEST_F(MpHses, PVariableWriteThenRead) {
  hses_position p{};
  p.type = HSES_POS_BASE;
  p.figure = 1;
  p.tool = 3;
  p.user = 0;
  const std::int32_t ax[8] = {647683, -545, -444563, -1561878, 48306, -1340989, 0, 0};
  std::memcpy(p.axis, ax, sizeof(ax));
  std::uint8_t blk[52];
  hses_encode_position(blk, &p);
  Bytes req = request_header(52, 7, 0x7F, 501, 0, 0x02);
  req.insert(req.end(), blk, blk + 52);
  EXPECT_EQ(handle(req), answer_header(0, 7, 0x02, 0, 0, 0));
  MP_P_VAR_BUFF v;
  mpHostGetP(501, &v);
  EXPECT_EQ(v.dtype, MP_BASE_DTYPE);
  EXPECT_EQ(v.tool_no, 3);
  EXPECT_EQ(v.fig_ctrl, 1);
  EXPECT_EQ(v.data[0], 647683);
  EXPECT_EQ(v.data[5], -1340989);

  Bytes rd = handle(request_header(0, 8, 0x7F, 501, 0, 0x01));
  Bytes want = answer_header(52, 8, 0x01, 0, 0, 0);
  want.insert(want.end(), blk, blk + 52);
  EXPECT_EQ(rd, want);
}

TEST_F(MpHses, ErrorAnswers) {
  // undefined position variable: status 0x1F, one word of added status 0xB001
  Bytes a = handle(request_header(0, 9, 0x7F, 1000, 0, 0x01));
  EXPECT_EQ(a, answer_header(0, 9, 0x01, 0x1F, 1, 0xB001));
  EXPECT_EQ(a[25], 0x1F);
  EXPECT_EQ(a[28], 0x01);
  EXPECT_EQ(a[29], 0xB0);
  // P write with a short position block
  Bytes req = request_header(20, 10, 0x7F, 501, 0, 0x02);
  req.resize(req.size() + 20, 0);
  EXPECT_EQ(head(handle(req)), answer_header(0, 10, 0x02, 0x1F, 1, HSES_ADD_BAD_DATA));
  // unknown command
  EXPECT_EQ(handle(request_header(0, 11, 0x99, 1, 0, 0x01)),
            answer_header(0, 11, 0x01, 0x1F, 1, HSES_ADD_BAD_COMMAND));
  // data size field disagrees with the datagram
  Bytes lying = request_header(4, 12, 0x72, 1, 0, 0x01);
  EXPECT_EQ(handle(lying), answer_header(0, 12, 0x01, 0x1F, 1, HSES_ADD_BAD_DATA));
  // not HSES at all: no answer
  Bytes junk = request_header(0, 13, 0x72, 1, 0, 0x01);
  junk[0] = 'X';
  EXPECT_TRUE(handle(junk).empty());
  EXPECT_TRUE(handle(Bytes(10, 0)).empty());
}

TEST_F(MpHses, IoBytes) {
  // write network input byte 2501 (25010-25017)
  Bytes w = request_header(1, 1, 0x78, 2501, 1, 0x10);
  w.push_back(0xA5);
  EXPECT_EQ(handle(w), answer_header(0, 1, 0x10, 0, 0, 0));
  EXPECT_EQ(mpHostGetIO(25010), 1);
  EXPECT_EQ(mpHostGetIO(25011), 0);
  EXPECT_EQ(mpHostGetIO(25012), 1);
  EXPECT_EQ(mpHostGetIO(25017), 1);
  Bytes r = handle(request_header(0, 2, 0x78, 2501, 1, 0x0E));
  Bytes want = answer_header(1, 2, 0x0E, 0, 0, 0);
  want.push_back(0xA5);
  EXPECT_EQ(r, want);
  // universal output 10030 is bit 0 of byte 1003; outputs are read-only for a PC
  mpHostSetIO(10030, 1);
  mpHostSetIO(10035, 1);
  r = handle(request_header(0, 3, 0x78, 1003, 1, 0x0E));
  ASSERT_EQ(r.size(), 33u);
  EXPECT_EQ(r[32], 0x21);
  Bytes wo = request_header(1, 4, 0x78, 1003, 1, 0x10);
  wo.push_back(0);
  EXPECT_EQ(handle(wo), answer_header(0, 4, 0x10, 0x1F, 1, HSES_ADD_READ_ONLY));
  EXPECT_EQ(mpHostGetIO(10030), 1);
}

TEST_F(MpHses, ByteVariableHandshake) {
  Bytes w = request_header(1, 5, 0x7A, 10, 1, 0x10);
  w.push_back(1);
  EXPECT_EQ(handle(w), answer_header(0, 5, 0x10, 0, 0, 0));
  int v = 0;
  mpHostGetB(10, &v);
  EXPECT_EQ(v, 1);
  mpHostSetB(11, 3);
  Bytes r = handle(request_header(0, 6, 0x7A, 11, 1, 0x0E));
  ASSERT_EQ(r.size(), 33u);
  EXPECT_EQ(r[32], 3);
}

TEST_F(MpHses, StatusAndAlarm) {
  mpHostSetRunning(1);
  mpHostSetServoOn(1);
  Bytes s = handle(request_header(0, 1, 0x72, 1, 0, 0x01));
  Bytes want = answer_header(8, 1, 0x01, 0, 0, 0);
  le32(want, 0x04 | 0x08 | 0x40 | 0x80);  // auto+cont, running, play, remote (fs100.py bits)
  le32(want, 0x40);                        // servo on, no alarm
  EXPECT_EQ(s, want);

  char text[] = "BINPICK write P501/P502 failed";
  mpSetAlarm(8010, text, 3);
  s = handle(request_header(0, 2, 0x72, 1, 2, 0x0E));
  want = answer_header(4, 2, 0x0E, 0, 0, 0);
  le32(want, 0x40 | 0x10);
  EXPECT_EQ(s, want);

  Bytes a = handle(request_header(0, 3, 0x70, 1, 0, 0x01));
  ASSERT_EQ(a.size(), 32u + 60u);
  EXPECT_EQ(head(a), answer_header(60, 3, 0x01, 0, 0, 0));
  Bytes code(a.begin() + 32, a.begin() + 36), sub(a.begin() + 36, a.begin() + 40);
  Bytes want_code, want_sub;
  le32(want_code, 8010);
  le32(want_sub, 3);
  EXPECT_EQ(code, want_code);
  EXPECT_EQ(sub, want_sub);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(a.data()) + 60, strlen(text)), text);
  // attribute 1 alone: the code
  Bytes a1 = handle(request_header(0, 4, 0x70, 1, 1, 0x0E));
  ASSERT_EQ(a1.size(), 36u);
  EXPECT_EQ(Bytes(a1.begin() + 32, a1.end()), want_code);
  // no second alarm: zeros
  Bytes a2 = handle(request_header(0, 5, 0x70, 2, 0, 0x01));
  ASSERT_EQ(a2.size(), 92u);
  for (size_t k = 32; k < a2.size(); ++k) EXPECT_EQ(a2[k], 0) << k;
}

TEST_F(MpHses, AnswerDecoderRoundTrip) {
  Bytes a = handle(request_header(0, 77, 0x7F, 1000, 0, 0x01));
  hses_answer an{};
  ASSERT_EQ(hses_decode_answer(a.data(), a.size(), &an), 0);
  EXPECT_EQ(an.req_id, 77);
  EXPECT_EQ(an.ack, 1);
  EXPECT_EQ(an.block, 0x80000000u);
  EXPECT_EQ(an.service, 0x81);
  EXPECT_EQ(an.status, 0x1F);
  EXPECT_EQ(an.added_size, 1);
  EXPECT_EQ(an.added_status, 0xB001);
  a.pop_back();  // shorter than a header
  EXPECT_EQ(hses_decode_answer(a.data(), a.size(), &an), HSES_E_SHORT);
  Bytes st = handle(request_header(0, 78, 0x72, 1, 0, 0x01));
  ASSERT_EQ(hses_decode_answer(st.data(), st.size(), &an), 0);
  EXPECT_EQ(an.data_size, 8);
  st.pop_back();  // data size field says 8, datagram carries 7
  EXPECT_EQ(hses_decode_answer(st.data(), st.size(), &an), HSES_E_DATA_SIZE);
  st[0] = 'Y';
  st[1] = 'e';
  EXPECT_EQ(hses_decode_answer(st.data(), st.size(), &an), HSES_E_MAGIC);
}

TEST_F(MpHses, UdpServerAnswers) {
  binpick::sim::HsesServer server;
  ASSERT_TRUE(server.start("127.0.0.1", 0));
  int fd = socket(AF_INET, SOCK_DGRAM, 0);
  ASSERT_GE(fd, 0);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(server.port());
  inet_pton(AF_INET, "127.0.0.1", &to.sin_addr);
  Bytes req = request_header(0, 99, 0x72, 1, 0, 0x01);
  ASSERT_EQ(sendto(fd, req.data(), req.size(), 0, reinterpret_cast<sockaddr*>(&to), sizeof(to)),
            static_cast<ssize_t>(req.size()));
  pollfd pfd{fd, POLLIN, 0};
  ASSERT_EQ(poll(&pfd, 1, 2000), 1);
  std::uint8_t buf[600];
  ssize_t n = recv(fd, buf, sizeof(buf), 0);
  ASSERT_EQ(n, 40);
  EXPECT_EQ(Bytes(buf, buf + 32), answer_header(8, 99, 0x01, 0, 0, 0));
  close(fd);
  server.stop();
}

}  // namespace
