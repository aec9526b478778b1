#pragma once
/// \file line_protocol.hpp
/// PC side of the line protocol v1 (robot_link/PROTOCOL.md): formatting of PC requests and
/// strict parsing of controller lines. Pure functions, no I/O, locale-independent.

#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace binpick::line {

constexpr int kProtocolVersion = 1;           ///< PROTOCOL.md section 10
constexpr std::size_t kMaxLine = 255;         ///< without LF / CR
constexpr std::uint64_t kMaxSeq = 999999999;  ///< 1..9 digits

/// `PICK seq nx ox ax px ny oy ay py nz oz az pz approach\n`: rotation with 9 decimals,
/// positions and approach with 6 (PROTOCOL.md section 7), via std::to_chars (no locale).
std::string formatPick(std::uint64_t seq, const Eigen::Isometry3d& T_rob_pick, double approach_mm);
std::string formatHello(std::uint64_t seq, std::string_view session);
std::string formatHeartbeat(std::uint64_t seq);
std::string formatStatus(std::uint64_t seq);

/// True for a valid HELLO session token: 1..16 of [A-Za-z0-9_.-].
bool validSession(std::string_view s);

enum class MsgType { Hello, Ack, Nak, Picked, Clear, Placed, Failed, Status, Heartbeat, Pose };

/// One parsed controller line (PROTOCOL.md section 4).
struct ControllerMsg {
  MsgType type = MsgType::Heartbeat;
  std::uint64_t seq = 0;
  std::string text;  ///< Ack: "P501"; Nak/Failed: reason; Hello: controller name
  int version = 0;   ///< Hello
  std::uint64_t pending = 0, active = 0, queued = 0;  ///< Status
  double pose[12] = {};                               ///< Pose (thesis order, mm)
};

/// Parses one line without its LF (a trailing CR is allowed). Returns nullopt for anything
/// that is not exactly a section-4 message: wrong keyword or case, bad or missing seq, extra
/// tokens, non-printable bytes, too long.
std::optional<ControllerMsg> parseControllerLine(std::string_view line);

}  // namespace binpick::line
