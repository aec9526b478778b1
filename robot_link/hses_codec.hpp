#pragma once
/// \file hses_codec.hpp
/// PC-side encoder/decoder of Yaskawa HSES packets (UDP 10040), byte-exact per
/// docs/yaskawa.md "HSES: the High Speed Ethernet Server": every field little-endian, 32-byte
/// header, 52-byte position block. Pure functions; no sockets.

#include <Eigen/Geometry>
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace binpick::hses {

constexpr std::size_t kHeaderSize = 32;
constexpr std::size_t kMaxData = 479;
constexpr std::size_t kPositionSize = 52;
constexpr std::size_t kAlarmSize = 60;
constexpr std::uint8_t kDivisionRobot = 1;
constexpr std::uint32_t kBlockAnswer = 0x80000000u;

/// Commands and services named in docs/yaskawa.md ("Commands", "Services").
enum Command : std::uint16_t {
  kCmdAlarm = 0x70,
  kCmdStatus = 0x72,
  kCmdIo = 0x78,
  kCmdBVar = 0x7A,
  kCmdPVar = 0x7F,
};
enum Service : std::uint8_t {
  kSvcGetAll = 0x01,
  kSvcSetAll = 0x02,
  kSvcGetSingle = 0x0E,
  kSvcSetSingle = 0x10,
};

/// Position block types: 0 pulse, 16 base, 17 robot, 18 user, 19 tool.
enum PosType : std::uint32_t { kPulse = 0, kBase = 16, kRobot = 17, kUser = 18, kTool = 19 };

struct Request {
  std::uint8_t division = kDivisionRobot;
  std::uint8_t req_id = 0;
  std::uint16_t command = 0;
  std::uint16_t instance = 0;
  std::uint8_t attribute = 0;
  std::uint8_t service = 0;
  std::vector<std::uint8_t> data;
};

struct Answer {
  std::uint8_t division = 0;
  std::uint8_t ack = 0;
  std::uint8_t req_id = 0;
  std::uint32_t block = 0;
  std::uint8_t service = 0;  ///< request service + 0x80
  std::uint8_t status = 0;   ///< 0 OK, else an error (0x1F)
  std::uint8_t added_size = 0;
  std::uint16_t added_status = 0;
  std::vector<std::uint8_t> data;
};

enum class DecodeError { None, Short, Magic, HeaderSize, DataSize, NotAnswer };
const char* toString(DecodeError e);

/// Request datagram: header (bytes 0..31) plus data. Empty when data exceeds kMaxData.
std::vector<std::uint8_t> encodeRequest(const Request& r);
/// Decodes an answer datagram; checks magic, header size, data size == rest of the datagram,
/// ack == 1 and the answer block number.
DecodeError decodeAnswer(const std::uint8_t* buf, std::size_t len, Answer& out);

/// 52-byte position block: u32 type, figure, tool, user frame, extended figure, then 8 x i32
/// (X Y Z in um, Rx Ry Rz in 0.0001 deg, 2 external axes).
struct Position {
  std::uint32_t type = kRobot;
  std::uint32_t figure = 0;
  std::uint32_t tool = 0;
  std::uint32_t user = 0;
  std::uint32_t ext_figure = 0;
  std::array<std::int32_t, 8> axis{};
  bool operator==(const Position& o) const {
    return type == o.type && figure == o.figure && tool == o.tool && user == o.user &&
           ext_figure == o.ext_figure && axis == o.axis;
  }
};
std::array<std::uint8_t, kPositionSize> encodePosition(const Position& p);
bool decodePosition(const std::uint8_t* buf, std::size_t len, Position& out);

/// Pose (mm) -> the position variable of poseToPVar (core/pose.hpp: X Y Z in 0.001 mm, Rx Ry Rz
/// in 0.0001 deg, R = Rz*Ry*Rx, its gimbal-lock rule); type/tool/user/figure/external axes kept
/// from `inout`. False when a value does not fit an i32 or is not finite.
bool poseToPosition(const Eigen::Isometry3d& T_mm, Position& inout);
/// The inverse: pvarToPose of the first six axes.
Eigen::Isometry3d positionToPose(const Position& p);

/// 0x72 status: two u32 words (fs100.py get_status bit meanings).
struct Status {
  std::uint32_t data1 = 0, data2 = 0;
  bool running() const { return (data1 & 0x08u) != 0; }
  bool play() const { return (data1 & 0x40u) != 0; }
  bool remote() const { return (data1 & 0x80u) != 0; }
  bool alarm() const { return (data2 & 0x10u) != 0; }
  bool servo_on() const { return (data2 & 0x40u) != 0; }
};
bool decodeStatus(const std::vector<std::uint8_t>& data, Status& out);

/// 0x70 alarm block (60 bytes): u32 code, u32 data, u32 type, 16 bytes time, 32 bytes name.
struct Alarm {
  std::uint32_t code = 0, data = 0, type = 0;
  std::string time, name;
};
bool decodeAlarm(const std::vector<std::uint8_t>& data, Alarm& out);

}  // namespace binpick::hses
