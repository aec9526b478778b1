#pragma once
/// \file robot_link_config.hpp
/// Configuration of the PC side of the robot link (robot_link/PROTOCOL.md): which backend,
/// where the controller is, the PC-side pose checks and each backend's timeouts. Every struct
/// is described for config_io.hpp's loaders and writers with `describe(v, c)`.

#include <Eigen/Core>
#include <string>

namespace binpick {

/// Checks the PC makes before a pose leaves it. A pose failing them is `Rejected` and never
/// sent. Keep the box inside the controller's (PROTOCOL.md section 3: X 0..1500,
/// Y -1000..1000, Z -800..500 mm by default) so the PC refuses first.
struct PoseLimits {
  Eigen::Vector3d workspace_min_mm{0.0, -1000.0, -800.0};   ///< grasp and approach point, mm
  Eigen::Vector3d workspace_max_mm{1500.0, 1000.0, 500.0};  ///< bounds included
  double ortho_tol = 1e-4;         ///< max |R^T R - I| entry; the controller allows 1e-3
  double max_approach_mm = 500.0;  ///< the controller's default limit
};

template <class V>
void describe(V& v, PoseLimits& c) {
  v("workspace_min_mm", c.workspace_min_mm, "mm",
    "workspace box, lower corner (grasp and approach point, robot base frame)");
  v("workspace_max_mm", c.workspace_max_mm, "mm", "workspace box, upper corner (included)");
  v("ortho_tol", c.ortho_tol, "", "max entry of |R^T R - I| accepted by the PC check");
  v("max_approach_mm", c.max_approach_mm, "mm", "longest approach distance sent");
}

/// The line-protocol client of the MotoPlus application (`kind: motoplus`).
struct MotoPlusLinkConfig {
  int connect_timeout_ms = 1000;    ///< TCP connect, and then the HELLO answer
  int heartbeat_ms = 300;           ///< send HEARTBEAT seq after this long without sending
  int heartbeat_timeout_ms = 1500;  ///< nothing received this long: reconnect
  int answer_timeout_ms = 2000;     ///< a PICK without ACK/NAK this long: reconnect and resend
  int reconnect_min_ms = 50;        ///< first reconnect delay; doubles per failed attempt
  int reconnect_max_ms = 5000;      ///< backoff ceiling
  int busy_retry_ms = 200;          ///< resend after NAK busy (or at the next CLEAR)
  int busy_timeout_ms = 30000;      ///< still busy after this long: Rejected "busy"
  std::string session;  ///< HELLO session token (1..16 of [A-Za-z0-9_.-]); "" = from start time
};

template <class V>
void describe(V& v, MotoPlusLinkConfig& c) {
  v("connect_timeout_ms", c.connect_timeout_ms, "ms", "TCP connect and HELLO answer timeout");
  v("heartbeat_ms", c.heartbeat_ms, "ms", "PC heartbeat period when it has nothing to send");
  v("heartbeat_timeout_ms", c.heartbeat_timeout_ms, "ms",
    "controller silent this long: drop the connection and reconnect");
  v("answer_timeout_ms", c.answer_timeout_ms, "ms",
    "PICK unanswered this long: reconnect and resend it (same seq)");
  v("reconnect_min_ms", c.reconnect_min_ms, "ms", "first reconnect delay (exponential backoff)");
  v("reconnect_max_ms", c.reconnect_max_ms, "ms", "longest reconnect delay");
  v("busy_retry_ms", c.busy_retry_ms, "ms", "resend delay after NAK busy");
  v("busy_timeout_ms", c.busy_timeout_ms, "ms", "give up on a busy controller: Rejected busy");
  v("session", c.session, "", "HELLO session token; empty = generated from the start time");
}

/// The HSES client (`kind: hses`): UDP robot commands, the PC plays the application's part
/// of the B010/B011 handshake with BINPICK.JBI (PROTOCOL.md, "HSES instead of the application").
struct HsesLinkConfig {
  int timeout_ms = 100;       ///< per request attempt
  int retries = 2;            ///< extra attempts after a timeout (same request id)
  int poll_ms = 10;           ///< handshake poll period (B010, B011)
  int status_ms = 500;        ///< status (0x72), alarm (0x70) and I/O (0x78) poll period
  int reconnect_min_ms = 50;  ///< after the controller stopped answering; doubles
  int reconnect_max_ms = 2000;
  int p_pick = 501;        ///< grasp pose variable
  int p_approach = 502;    ///< approach pose variable
  int p_template = 503;    ///< type, tool, user frame, figure and external axes come from here
  int p_job_pick = 506;    ///< the job's copy of the grasp pose (tells whether a pose was taken)
  int b_ready = 10;        ///< pose ready: PC sets 1, the job clears it when it takes the pose
  int b_event = 11;        ///< event mailbox: job writes 1..5, PC answers with 0
  int io_inputs_byte = 1;  ///< I/O byte read for /status (1 = IN#(1)..IN#(8), 00010-00017)
};

template <class V>
void describe(V& v, HsesLinkConfig& c) {
  v("timeout_ms", c.timeout_ms, "ms", "answer timeout per attempt");
  v("retries", c.retries, "", "extra attempts after a timeout");
  v("poll_ms", c.poll_ms, "ms", "handshake poll period (B010 / B011)");
  v("status_ms", c.status_ms, "ms", "status, alarm and I/O poll period");
  v("reconnect_min_ms", c.reconnect_min_ms, "ms",
    "first retry delay once the controller is silent");
  v("reconnect_max_ms", c.reconnect_max_ms, "ms", "longest retry delay");
  v("p_pick", c.p_pick, "", "P variable of the grasp pose");
  v("p_approach", c.p_approach, "", "P variable of the approach pose");
  v("p_template", c.p_template, "", "P variable whose type/tool/user frame/figure are copied");
  v("p_job_pick", c.p_job_pick, "", "the job's copy of the grasp pose");
  v("b_ready", c.b_ready, "", "B variable: pose ready");
  v("b_event", c.b_event, "", "B variable: job event mailbox");
  v("io_inputs_byte", c.io_inputs_byte, "", "I/O byte number read for the state line");
}

/// What `makeRobotLink` builds. `port` 0 means the backend's default (11000 for motoplus,
/// 10040 for hses).
struct RobotLinkConfig {
  std::string kind = "motoplus";  ///< "motoplus" | "hses" (the cell adds "sim")
  std::string host = "127.0.0.1";
  int port = 0;
  double approach_mm = -1.0;  ///< >= 0 replaces every request's approach_mm; < 0 keeps it
  PoseLimits limits;
  MotoPlusLinkConfig motoplus;
  HsesLinkConfig hses;
};

template <class V>
void describe(V& v, RobotLinkConfig& c) {
  v("kind", c.kind, "", "robot backend: motoplus (line protocol) | hses (UDP 10040); the cell adds sim");
  v("host", c.host, "", "controller address (IPv4 or host name)");
  v("port", c.port, "", "controller port; 0 = 11000 (motoplus) or 10040 (hses)");
  v("approach_mm", c.approach_mm, "mm", ">= 0 overrides the approach of every pick; < 0 keeps it");
  describe(v, c.limits);
  v.section("motoplus", c.motoplus, "line protocol client (robot_link/PROTOCOL.md)");
  v.section("hses", c.hses, "HSES client");
}

}  // namespace binpick
