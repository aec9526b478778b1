#pragma once
/// \file motoplus_link.hpp
/// `RobotLink` over the line protocol v2 (robot_link/PROTOCOL.md) to the MotoPlus application
/// on the FS100 or to `binpick-controller-sim`.
///
/// One I/O thread owns the TCP connection: connect with timeout, the controller's CHALLENGE
/// answered by a HELLO carrying this process' session token and HMAC-SHA256 of the challenge
/// under the shared secret (`secret_file`), heartbeats both ways (the controller silent for
/// `heartbeat_timeout_ms` -> reconnect), reconnect with exponential backoff, and resend of
/// every PICK without an answer after a reconnect (same seq, so the controller answers from
/// memory instead of moving twice). After a reconnect, the controller's journal tells what
/// became of every accepted pick whose end was not seen: placed and failed ones are counted as
/// such; one the controller no longer knows (it restarted) ends as `Failed`
/// "lost_in_controller_restart" instead of waiting forever.

#include <cstdint>
#include <memory>
#include <string>

#include "robot_link/robot.hpp"
#include "robot_link/robot_link_config.hpp"

namespace binpick {

class MotoPlusLink final : public RobotLink {
 public:
  /// Counters, for tests and the state line.
  struct Stats {
    std::uint64_t connects = 0;       ///< sessions established (HELLO answered)
    std::uint64_t disconnects = 0;    ///< established sessions lost
    std::uint64_t resends = 0;        ///< PICK lines sent again after a reconnect or busy
    std::uint64_t garbage_lines = 0;  ///< controller lines that did not parse
    std::uint64_t unknown_seq = 0;    ///< answers/events for no request of ours
    std::uint64_t heartbeats_sent = 0;
    std::uint64_t journal_answers = 0;  ///< picks whose fate came from the journal
    std::uint64_t repeated_events = 0;  ///< a pick's PICKED, CLEAR or FAILED again: dropped
  };

  /// Starts the I/O thread, which connects at once. Uses config.host, config.port (0 =
  /// 11000), config.limits and config.approach_mm (RobotLink's checks) and config.motoplus.
  /// Throws ConfigError when config.motoplus.secret_file is missing, not private or malformed.
  explicit MotoPlusLink(const RobotLinkConfig& config);
  ~MotoPlusLink() override;
  MotoPlusLink(const MotoPlusLink&) = delete;
  MotoPlusLink& operator=(const MotoPlusLink&) = delete;

  bool ready() const override;
  std::string describeState() const override;

  Stats stats() const;
  /// The HELLO session token in use.
  std::string session() const;

 private:
  /// Queues a request RobotLink::submit checked (ids 1..999999999: the wire's seq); it goes
  /// out as soon as a session is up.
  std::string enqueue(const PickRequest& request, double approach_mm) override;
  void halt() override;

  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace binpick
