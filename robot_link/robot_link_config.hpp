#pragma once
/// \file robot_link_config.hpp
/// Configuration of the PC side of the robot link (robot_link/PROTOCOL.md): which backend,
/// where the controller is, the PC-side pose checks and each backend's timeouts. Every struct
/// is described for config_io.hpp's loaders and writers with `describe(v, c)`.

#include <Eigen/Core>
#include <string>

#include "core/describe.hpp"
#include "robot_link/line_protocol.hpp"

namespace binpick {

/// Checks the PC makes before a pose leaves it. A pose failing them is `Rejected` and never
/// sent. Keep the box inside the controller's (PROTOCOL.md section 3: X 0..1500,
/// Y -1000..1000, Z -800..500 mm by default) so the PC refuses first.
struct PoseLimits {
  Eigen::Vector3d workspace_min_mm{0.0, -1000.0, -800.0};
  Eigen::Vector3d workspace_max_mm{1500.0, 1000.0, 500.0};
  double ortho_tol = 1e-4;
  double max_approach_mm = 500.0;
};

/// Ranges: positions within 10 m of the robot base (an arm reaches 1-4 m; the controller's int32
/// of 0.001 mm would allow 2147 m); the PC's tolerance at most the controller's 1e-3
/// (PROTOCOL.md section 3), and an approach at most 1000 mm (the controller's default cap: 500).
template <class V>
void describe(V& v, PoseLimits& c) {
  BINPICK_KEY(v, c, workspace_min_mm, "mm", Range{-10000, 10000},
              "workspace box, lower corner (grasp and approach point, robot base frame)");
  BINPICK_KEY(v, c, workspace_max_mm, "mm", Range{-10000, 10000},
              "workspace box, upper corner (included)");
  BINPICK_KEY(v, c, ortho_tol, "", Range{1e-9, 1e-3},
              "max entry of |R^T R - I| accepted by the PC check");
  BINPICK_KEY(v, c, max_approach_mm, "mm", Range{0, 1000}, "longest approach distance sent");
}
inline void check(const PoseLimits& c) {
  checkBelow(c.workspace_min_mm, c.workspace_max_mm, "workspace_min_mm", "workspace_max_mm");
}

/// The line-protocol client of the MotoPlus application (`kind: motoplus`).
struct MotoPlusLinkConfig {
  int connect_timeout_ms = 1000;
  int heartbeat_ms = 300;
  int heartbeat_timeout_ms = 1500;
  int answer_timeout_ms = 2000;
  int reconnect_min_ms = 50;
  int reconnect_max_ms = 5000;
  int busy_retry_ms = 200;
  int busy_timeout_ms = 30000;
  std::string session;
  std::string secret_file;
};

/// Ranges: periods from 1 ms (the link's event loop) and timeouts up to 10 min (1 h for a busy
/// controller, whose job may wait for an operator); a heartbeat of 0 would flood the controller.
template <class V>
void describe(V& v, MotoPlusLinkConfig& c) {
  BINPICK_KEY(v, c, connect_timeout_ms, "ms", Range{10, 600000},
              "TCP connect and HELLO answer timeout");
  BINPICK_KEY(v, c, heartbeat_ms, "ms", Range{10, 60000},
              "PC heartbeat period when it has nothing to send (below the controller's "
              "pc_timeout_ms, 5000 by default, which drops a silent PC)");
  BINPICK_KEY(v, c, heartbeat_timeout_ms, "ms", Range{10, 600000},
              "controller silent this long: drop the connection and reconnect");
  BINPICK_KEY(v, c, answer_timeout_ms, "ms", Range{10, 600000},
              "PICK unanswered this long: reconnect and resend it (same seq)");
  BINPICK_KEY(v, c, reconnect_min_ms, "ms", Range{1, 600000},
              "first reconnect delay (exponential backoff)");
  BINPICK_KEY(v, c, reconnect_max_ms, "ms", Range{1, 600000}, "longest reconnect delay");
  BINPICK_KEY(v, c, busy_retry_ms, "ms", Range{1, 60000}, "resend delay after NAK busy");
  BINPICK_KEY(v, c, busy_timeout_ms, "ms", Range{1, 3600000},
              "give up on a busy controller: Rejected busy");
  // Any: a token of the protocol's syntax, which check() tests (a range cannot say it).
  BINPICK_KEY(v, c, session, "", Any{},
              "HELLO session token (1-16 of A-Z a-z 0-9 _ - .); empty = generated from the start "
              "time");
  // Optional here: only kind motoplus needs it (check(RobotLinkConfig)).
  BINPICK_KEY(v, c, secret_file, "", Path{Path::File, Path::Optional},
              "file holding the shared secret of the HELLO challenge (16-128 bytes, mode 0600; "
              "the same as the controller's)");
}
inline void check(const MotoPlusLinkConfig& c) {
  checkNotAbove(c.reconnect_min_ms, c.reconnect_max_ms, "reconnect_min_ms", "reconnect_max_ms");
  if (!(c.heartbeat_ms < c.heartbeat_timeout_ms))
    throw KeyError("heartbeat_ms", "must be below heartbeat_timeout_ms (" +
                                       std::to_string(c.heartbeat_timeout_ms) + "), got " +
                                       std::to_string(c.heartbeat_ms));
  checkNotAbove(c.busy_retry_ms, c.busy_timeout_ms, "busy_retry_ms", "busy_timeout_ms");
  // An invalid token would be replaced silently by a generated one (PROTOCOL.md: session).
  if (!c.session.empty() && !line::validSession(c.session))
    throw KeyError("session", "expected 1 to 16 of A-Z a-z 0-9 _ - ., got '" + c.session + "'");
}

/// The HSES client (`kind: hses`): UDP robot commands, the PC plays the application's part
/// of the B010/B011 handshake with BINPICK.JBI (PROTOCOL.md, "HSES instead of the application").
struct HsesLinkConfig {
  int timeout_ms = 100;
  int retries = 2;
  int poll_ms = 10;
  int status_ms = 500;
  int reconnect_min_ms = 50;
  int reconnect_max_ms = 2000;
  int p_pick = 501;
  int p_approach = 502;
  int p_template = 503;
  int p_job_pick = 506;
  int b_ready = 10;
  int b_event = 11;
  int io_inputs_byte = 1;
};

/// Ranges: UDP answers within 10 s, polls from 1 ms; variable and I/O numbers fit HSES's 16-bit
/// instance field (0 to 65535).
template <class V>
void describe(V& v, HsesLinkConfig& c) {
  BINPICK_KEY(v, c, timeout_ms, "ms", Range{1, 10000}, "answer timeout per attempt");
  BINPICK_KEY(v, c, retries, "", Range{0, 100}, "extra attempts after a timeout");
  BINPICK_KEY(v, c, poll_ms, "ms", Range{1, 10000}, "handshake poll period (B010 / B011)");
  BINPICK_KEY(v, c, status_ms, "ms", Range{1, 60000}, "status, alarm and I/O poll period");
  BINPICK_KEY(v, c, reconnect_min_ms, "ms", Range{1, 600000},
              "first retry delay once the controller is silent");
  BINPICK_KEY(v, c, reconnect_max_ms, "ms", Range{1, 600000}, "longest retry delay");
  BINPICK_KEY(v, c, p_pick, "", Range{0, 65535}, "P variable of the grasp pose");
  BINPICK_KEY(v, c, p_approach, "", Range{0, 65535}, "P variable of the approach pose");
  BINPICK_KEY(v, c, p_template, "", Range{0, 65535},
              "P variable whose type/tool/user frame/figure are copied");
  BINPICK_KEY(v, c, p_job_pick, "", Range{0, 65535}, "the job's copy of the grasp pose");
  BINPICK_KEY(v, c, b_ready, "", Range{0, 65535}, "B variable: pose ready");
  BINPICK_KEY(v, c, b_event, "", Range{0, 65535}, "B variable: job event mailbox");
  BINPICK_KEY(v, c, io_inputs_byte, "", Range{0, 65535}, "I/O byte number read for the state line");
}
/// Two roles on one variable would overwrite each other.
inline void check(const HsesLinkConfig& c) {
  checkNotAbove(c.reconnect_min_ms, c.reconnect_max_ms, "reconnect_min_ms", "reconnect_max_ms");
  const std::pair<const char*, int> p[] = {{"p_pick", c.p_pick},
                                           {"p_approach", c.p_approach},
                                           {"p_template", c.p_template},
                                           {"p_job_pick", c.p_job_pick}};
  for (std::size_t i = 0; i < 4; ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (p[i].second == p[j].second)
        throw KeyError(p[i].first, std::string("must differ from ") + p[j].first + ", both P" +
                                       std::to_string(p[i].second));
  if (c.b_ready == c.b_event)
    throw KeyError("b_event", "must differ from b_ready, both B" + std::to_string(c.b_event));
}

/// What `makeRobotLink` builds. `port` 0 means the backend's default (11000 for motoplus,
/// 10040 for hses).
struct RobotLinkConfig {
  std::string kind = "motoplus";
  std::string host = "127.0.0.1";
  int port = 0;
  double approach_mm = -1.0;
  PoseLimits limits;
  MotoPlusLinkConfig motoplus;
  HsesLinkConfig hses;
};

template <class V>
void describe(V& v, RobotLinkConfig& c) {
  // sim: the cell's in-process robot (cell/cell_config.hpp), which shares these keys.
  BINPICK_KEY(v, c, kind, "", OneOf{"motoplus", "hses", "sim"},
              "robot backend: motoplus (line protocol) | hses (UDP 10040); the cell adds sim");
  BINPICK_KEY(v, c, host, "", Address{}, "controller address (IPv4 or host name)");
  BINPICK_KEY(v, c, port, "", Range{0, 65535},
              "controller port; 0 = 11000 (motoplus) or 10040 (hses)");
  BINPICK_KEY(v, c, approach_mm, "mm", Range{-1, 1000},
              ">= 0 overrides the approach of every pick; -1 keeps it");
  describe(v, c.limits);
  BINPICK_SECTION(v, c, motoplus, "line protocol client (robot_link/PROTOCOL.md)");
  BINPICK_SECTION(v, c, hses, "HSES client");
}
/// The limits are described among these keys; an override above the longest approach would make
/// the PC refuse every pick.
inline void check(const RobotLinkConfig& c) {
  check(c.limits);
  if (c.kind == "motoplus" && c.motoplus.secret_file.empty())
    throw KeyError("motoplus.secret_file",
                   "empty; the controller signs a PC in with this shared secret (PROTOCOL.md "
                   "section 3)");
  if (c.approach_mm >= 0)
    checkNotAbove(c.approach_mm, c.limits.max_approach_mm, "approach_mm", "max_approach_mm");
}

}  // namespace binpick
