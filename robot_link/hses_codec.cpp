#include "robot_link/hses_codec.hpp"

#include "core/pose.hpp"

#include <cmath>
#include <cstring>

namespace binpick::hses {

namespace {
void put16(std::uint8_t* p, std::uint16_t v) {
  p[0] = static_cast<std::uint8_t>(v & 0xFF);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}
void put32(std::uint8_t* p, std::uint32_t v) {
  for (int k = 0; k < 4; ++k) p[k] = static_cast<std::uint8_t>((v >> (8 * k)) & 0xFF);
}
std::uint16_t get16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
std::uint32_t get32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}
std::string cstr(const std::uint8_t* p, std::size_t n) {
  std::size_t k = 0;
  while (k < n && p[k] != 0) ++k;
  return std::string(reinterpret_cast<const char*>(p), k);
}
}  // namespace

const char* toString(DecodeError e) {
  switch (e) {
    case DecodeError::None:
      return "ok";
    case DecodeError::Short:
      return "short";
    case DecodeError::Magic:
      return "magic";
    case DecodeError::HeaderSize:
      return "header_size";
    case DecodeError::DataSize:
      return "data_size";
    case DecodeError::NotAnswer:
      return "not_answer";
  }
  return "?";
}

std::vector<std::uint8_t> encodeRequest(const Request& r) {
  if (r.data.size() > kMaxData) return {};
  std::vector<std::uint8_t> out(kHeaderSize + r.data.size(), 0);
  std::uint8_t* p = out.data();
  std::memcpy(p, "YERC", 4);
  put16(p + 4, static_cast<std::uint16_t>(kHeaderSize));
  put16(p + 6, static_cast<std::uint16_t>(r.data.size()));
  p[8] = 3;  // reserve
  p[9] = r.division;
  p[10] = 0;  // ack: request
  p[11] = r.req_id;
  put32(p + 12, 0);  // block number
  std::memcpy(p + 16, "99999999", 8);
  put16(p + 24, r.command);
  put16(p + 26, r.instance);
  p[28] = r.attribute;
  p[29] = r.service;
  put16(p + 30, 0);
  if (!r.data.empty()) std::memcpy(p + kHeaderSize, r.data.data(), r.data.size());
  return out;
}

DecodeError decodeAnswer(const std::uint8_t* buf, std::size_t len, Answer& out) {
  if (buf == nullptr || len < kHeaderSize) return DecodeError::Short;
  if (std::memcmp(buf, "YERC", 4) != 0) return DecodeError::Magic;
  if (get16(buf + 4) != kHeaderSize) return DecodeError::HeaderSize;
  const std::uint16_t n = get16(buf + 6);
  if (n > kMaxData || kHeaderSize + n != len) return DecodeError::DataSize;
  if (buf[10] != 1 || get32(buf + 12) != kBlockAnswer) return DecodeError::NotAnswer;
  out.division = buf[9];
  out.ack = buf[10];
  out.req_id = buf[11];
  out.block = get32(buf + 12);
  out.service = buf[24];
  out.status = buf[25];
  out.added_size = buf[26];
  out.added_status = get16(buf + 28);
  out.data.assign(buf + kHeaderSize, buf + kHeaderSize + n);
  return DecodeError::None;
}

std::array<std::uint8_t, kPositionSize> encodePosition(const Position& p) {
  std::array<std::uint8_t, kPositionSize> out{};
  put32(out.data() + 0, p.type);
  put32(out.data() + 4, p.figure);
  put32(out.data() + 8, p.tool);
  put32(out.data() + 12, p.user);
  put32(out.data() + 16, p.ext_figure);
  for (int k = 0; k < 8; ++k) put32(out.data() + 20 + 4 * k, static_cast<std::uint32_t>(p.axis[k]));
  return out;
}

bool decodePosition(const std::uint8_t* buf, std::size_t len, Position& out) {
  if (buf == nullptr || len != kPositionSize) return false;
  out.type = get32(buf + 0);
  out.figure = get32(buf + 4);
  out.tool = get32(buf + 8);
  out.user = get32(buf + 12);
  out.ext_figure = get32(buf + 16);
  for (int k = 0; k < 8; ++k) out.axis[k] = static_cast<std::int32_t>(get32(buf + 20 + 4 * k));
  return true;
}

bool poseToPosition(const Eigen::Isometry3d& T, Position& inout) {
  PVar v;
  try {
    v = poseToPVar(T);  // the PC side's one conversion (core/pose.hpp), gimbal lock included
  } catch (const std::invalid_argument&) {
    return false;
  }
  Position q = inout;
  q.axis[0] = v.x;
  q.axis[1] = v.y;
  q.axis[2] = v.z;
  q.axis[3] = v.rx;
  q.axis[4] = v.ry;
  q.axis[5] = v.rz;
  inout = q;
  return true;
}

Eigen::Isometry3d positionToPose(const Position& p) {
  return pvarToPose(PVar{p.axis[0], p.axis[1], p.axis[2], p.axis[3], p.axis[4], p.axis[5]});
}

bool decodeStatus(const std::vector<std::uint8_t>& d, Status& out) {
  if (d.size() != 8) return false;
  out.data1 = get32(d.data());
  out.data2 = get32(d.data() + 4);
  return true;
}

bool decodeAlarm(const std::vector<std::uint8_t>& d, Alarm& out) {
  if (d.size() != kAlarmSize) return false;
  out.code = get32(d.data());
  out.data = get32(d.data() + 4);
  out.type = get32(d.data() + 8);
  out.time = cstr(d.data() + 12, 16);
  out.name = cstr(d.data() + 28, 32);
  return true;
}

}  // namespace binpick::hses
