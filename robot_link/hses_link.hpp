#pragma once
/// \file hses_link.hpp
/// `RobotLink` over HSES (UDP 10040): no application on the controller, the PC plays its part
/// of the handshake with BINPICK.JBI (robot_link/PROTOCOL.md, "HSES instead of the
/// application"): write P502 (approach) and P501 (grasp) with 0x7F, read them back, set
/// B010 = 1 with 0x7A; poll B010 (taken) and B011 (job events, answered with 0); read status
/// (0x72), the latest alarm (0x70) and an input byte (0x78) for the state line.

#include <cstdint>
#include <memory>
#include <string>

#include "robot_link/robot.hpp"
#include "robot_link/hses_codec.hpp"
#include "robot_link/robot_link_config.hpp"

namespace binpick {

/// Synchronous HSES request/answer over one UDP socket, with request ids (u8, echoed by the
/// controller; stale or foreign datagrams are dropped), a timeout per attempt and retries.
/// Not thread-safe: one owner thread.
class HsesClient {
 public:
  struct Stats {
    std::uint64_t requests = 0;
    std::uint64_t retries = 0;
    std::uint64_t timeouts = 0;     ///< requests that got no answer after every retry
    std::uint64_t bad_answers = 0;  ///< datagrams that did not decode or had another id
  };

  HsesClient(std::string host, int port, int timeout_ms, int retries);
  ~HsesClient();
  HsesClient(const HsesClient&) = delete;
  HsesClient& operator=(const HsesClient&) = delete;

  /// Creates the socket and resolves the host. False with `err` on failure.
  bool open(std::string* err);
  /// Sends `rq` (its req_id is assigned here) until a matching answer arrives or every attempt
  /// timed out. True when an answer arrived; the caller checks `ans.status`.
  bool transact(hses::Request rq, hses::Answer& ans, std::string* err);

  // Convenience wrappers: true only for an OK answer with the expected data size.
  bool readB(int var, int& value, std::string* err);
  bool writeB(int var, int value, std::string* err);
  bool readP(int var, hses::Position& p, std::string* err);
  bool writeP(int var, const hses::Position& p, std::string* err);
  bool readStatus(hses::Status& s, std::string* err);
  bool readAlarm(int instance, hses::Alarm& a, std::string* err);
  bool readIo(int byte_no, std::uint8_t& value, std::string* err);
  bool writeIo(int byte_no, std::uint8_t value, std::string* err);

  /// True when the last failure was a timeout (no answer) rather than an error answer.
  bool lastWasTimeout() const { return last_timeout_; }
  const Stats& stats() const { return stats_; }

 private:
  bool ok(const hses::Answer& a, std::size_t want_size, const char* what, std::string* err);
  std::string host_;
  int port_;
  int timeout_ms_;
  int retries_;
  int fd_ = -1;
  std::uint8_t next_id_ = 0;
  bool last_timeout_ = false;
  Stats stats_;
};

class HsesLink final : public RobotLink {
 public:
  /// Starts the poll thread. Uses config.host, config.port (0 = 10040), config.limits and
  /// config.approach_mm (RobotLink's checks) and config.hses.
  explicit HsesLink(const RobotLinkConfig& config);
  ~HsesLink() override;
  HsesLink(const HsesLink&) = delete;
  HsesLink& operator=(const HsesLink&) = delete;

  /// True while the controller answers.
  bool ready() const override;
  std::string describeState() const override;

  /// The client's counters (copied under the link's lock).
  HsesClient::Stats clientStats() const;

 private:
  /// Queues a request RobotLink::submit checked (no id cap: HSES request ids are the client's
  /// own); it is written when the pose slot is free (B010 = 0).
  std::string enqueue(const PickRequest& request, double approach_mm) override;
  void halt() override;

  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace binpick
