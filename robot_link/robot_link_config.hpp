#pragma once
/// \file robot_link_config.hpp
/// Configuration of the PC side of the robot link (robot_link/PROTOCOL.md): which backend,
/// where the controller is, the PC-side pose checks and each backend's timeouts. Every struct
/// is described for config_io.hpp's loaders and writers with `describe(v, c)`.

#include <Eigen/Core>
#include <string>

#include "core/describe.hpp"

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

template <class V>
void describe(V& v, PoseLimits& c) {
  BINPICK_KEY(v, c, workspace_min_mm, "mm",
              "workspace box, lower corner (grasp and approach point, robot base frame)");
  BINPICK_KEY(v, c, workspace_max_mm, "mm", "workspace box, upper corner (included)");
  BINPICK_KEY(v, c, ortho_tol, "", "max entry of |R^T R - I| accepted by the PC check");
  BINPICK_KEY(v, c, max_approach_mm, "mm", "longest approach distance sent");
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
};

template <class V>
void describe(V& v, MotoPlusLinkConfig& c) {
  BINPICK_KEY(v, c, connect_timeout_ms, "ms", "TCP connect and HELLO answer timeout");
  BINPICK_KEY(v, c, heartbeat_ms, "ms", "PC heartbeat period when it has nothing to send");
  BINPICK_KEY(v, c, heartbeat_timeout_ms, "ms",
              "controller silent this long: drop the connection and reconnect");
  BINPICK_KEY(v, c, answer_timeout_ms, "ms",
              "PICK unanswered this long: reconnect and resend it (same seq)");
  BINPICK_KEY(v, c, reconnect_min_ms, "ms", "first reconnect delay (exponential backoff)");
  BINPICK_KEY(v, c, reconnect_max_ms, "ms", "longest reconnect delay");
  BINPICK_KEY(v, c, busy_retry_ms, "ms", "resend delay after NAK busy");
  BINPICK_KEY(v, c, busy_timeout_ms, "ms", "give up on a busy controller: Rejected busy");
  BINPICK_KEY(v, c, session, "", "HELLO session token; empty = generated from the start time");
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

template <class V>
void describe(V& v, HsesLinkConfig& c) {
  BINPICK_KEY(v, c, timeout_ms, "ms", "answer timeout per attempt");
  BINPICK_KEY(v, c, retries, "", "extra attempts after a timeout");
  BINPICK_KEY(v, c, poll_ms, "ms", "handshake poll period (B010 / B011)");
  BINPICK_KEY(v, c, status_ms, "ms", "status, alarm and I/O poll period");
  BINPICK_KEY(v, c, reconnect_min_ms, "ms", "first retry delay once the controller is silent");
  BINPICK_KEY(v, c, reconnect_max_ms, "ms", "longest retry delay");
  BINPICK_KEY(v, c, p_pick, "", "P variable of the grasp pose");
  BINPICK_KEY(v, c, p_approach, "", "P variable of the approach pose");
  BINPICK_KEY(v, c, p_template, "", "P variable whose type/tool/user frame/figure are copied");
  BINPICK_KEY(v, c, p_job_pick, "", "the job's copy of the grasp pose");
  BINPICK_KEY(v, c, b_ready, "", "B variable: pose ready");
  BINPICK_KEY(v, c, b_event, "", "B variable: job event mailbox");
  BINPICK_KEY(v, c, io_inputs_byte, "", "I/O byte number read for the state line");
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
  BINPICK_KEY(v, c, kind, "",
              "robot backend: motoplus (line protocol) | hses (UDP 10040); the cell adds sim");
  BINPICK_KEY(v, c, host, "", "controller address (IPv4 or host name)");
  BINPICK_KEY(v, c, port, "", "controller port; 0 = 11000 (motoplus) or 10040 (hses)");
  BINPICK_KEY(v, c, approach_mm, "mm", ">= 0 overrides the approach of every pick; < 0 keeps it");
  describe(v, c.limits);
  BINPICK_SECTION(v, c, motoplus, "line protocol client (robot_link/PROTOCOL.md)");
  BINPICK_SECTION(v, c, hses, "HSES client");
}

}  // namespace binpick
