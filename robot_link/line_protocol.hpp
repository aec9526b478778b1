#pragma once
/// \file line_protocol.hpp
/// PC side of the line protocol v2 (robot_link/PROTOCOL.md): formatting of PC requests, the
/// HELLO challenge's answer, and strict parsing of controller lines. No I/O, locale-independent.

#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace binpick::line {

constexpr int kProtocolVersion = 2;           ///< PROTOCOL.md section 10
constexpr std::size_t kMaxLine = 255;         ///< without LF / CR
constexpr std::uint64_t kMaxSeq = 999999999;  ///< 1..9 digits

/// `PICK seq nx ox ax px ny oy ay py nz oz az pz approach\n`: rotation with 9 decimals,
/// positions and approach with 6 (PROTOCOL.md section 7), via std::to_chars (no locale).
std::string formatPick(std::uint64_t seq, const Eigen::Isometry3d& T_rob_pick, double approach_mm);
/// `HELLO seq 2 session mac\n`; mac from helloMac.
std::string formatHello(std::uint64_t seq, std::string_view session, std::string_view mac);
/// `JOURNAL seq pick_seq\n`: the fate of one PICK of this session.
std::string formatJournal(std::uint64_t seq, std::uint64_t pick_seq);
/// The answer to `CHALLENGE 0 nonce`: lower-case hex HMAC-SHA256(secret, "nonce session version")
/// (PROTOCOL.md section 3, "Authentication"), by OpenSSL.
std::string helloMac(std::string_view secret, std::string_view nonce, std::string_view session,
                     int version = kProtocolVersion);
std::string formatHeartbeat(std::uint64_t seq);
std::string formatStatus(std::uint64_t seq);

/// True for a valid HELLO session token: 1..16 of [A-Za-z0-9_.-].
bool validSession(std::string_view s);

enum class MsgType {
  Hello,
  Ack,
  Nak,
  Picked,
  Clear,
  Placed,
  Failed,
  Status,
  Heartbeat,
  Pose,
  Challenge,
  Journal
};

/// One parsed controller line (PROTOCOL.md section 4).
struct ControllerMsg {
  MsgType type = MsgType::Heartbeat;
  std::uint64_t seq = 0;
  std::string text;            ///< Ack: "P501"; Nak/Failed: reason; Hello: controller name;
                               ///< Challenge: the nonce (32 hex digits); Journal: the fate
  std::string reason;          ///< Journal: the reason of `failed` / `refused`
  std::uint64_t pick_seq = 0;  ///< Journal: the PICK it is about
  int version = 0;   ///< Hello
  std::uint64_t pending = 0, active = 0, queued = 0;  ///< Status
  double pose[12] = {};                               ///< Pose (thesis order, mm)
};

/// Parses one line without its LF (a trailing CR is allowed). Returns nullopt for anything
/// that is not exactly a section-4 message: wrong keyword or case, bad or missing seq, extra
/// tokens, non-printable bytes, too long.
std::optional<ControllerMsg> parseControllerLine(std::string_view line);

}  // namespace binpick::line
