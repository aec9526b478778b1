#include "robot_link/line_protocol.hpp"

#include <openssl/evp.h>
#include <openssl/hmac.h>

#include <charconv>
#include <cmath>
#include <vector>

namespace binpick::line {

namespace {

void appendNumber(std::string& out, double v, int decimals) {
  char buf[64];
  if (v == 0.0) v = 0.0;  // no "-0.000"
  auto r = std::to_chars(buf, buf + sizeof(buf), v, std::chars_format::fixed, decimals);
  out.push_back(' ');
  if (r.ec == std::errc())
    out.append(buf, r.ptr);
  else
    out.append("nan");  // too large for the buffer: the controller refuses it
}

void appendUint(std::string& out, std::uint64_t v) {
  char buf[24];
  auto r = std::to_chars(buf, buf + sizeof(buf), v);
  out.append(buf, r.ptr);
}

bool isBlank(char c) { return c == ' ' || c == '\t'; }

std::vector<std::string_view> tokens(std::string_view s) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && isBlank(s[i])) ++i;
    std::size_t j = i;
    while (j < s.size() && !isBlank(s[j])) ++j;
    if (j > i) out.push_back(s.substr(i, j - i));
    i = j;
  }
  return out;
}

bool parseSeq(std::string_view t, std::uint64_t& out, bool allow_zero) {
  if (t.empty() || t.size() > 9) return false;
  std::uint64_t v = 0;
  for (char c : t) {
    if (c < '0' || c > '9') return false;
    v = v * 10 + static_cast<std::uint64_t>(c - '0');
  }
  if (v == 0 && !allow_zero) return false;
  out = v;
  return true;
}

bool parseField(std::string_view t, std::string_view key, std::uint64_t& out) {
  if (t.size() <= key.size() || t.substr(0, key.size()) != key) return false;
  return parseSeq(t.substr(key.size()), out, true);
}

// PROTOCOL.md's number grammar, then from_chars (locale-free) on the validated text.
bool parseNumber(std::string_view t, double& out) {
  std::size_t i = 0;
  if (i < t.size() && (t[i] == '+' || t[i] == '-')) ++i;
  std::size_t int_digits = 0, frac_digits = 0;
  while (i < t.size() && t[i] >= '0' && t[i] <= '9') ++i, ++int_digits;
  if (i < t.size() && t[i] == '.') {
    ++i;
    while (i < t.size() && t[i] >= '0' && t[i] <= '9') ++i, ++frac_digits;
  }
  if (int_digits + frac_digits == 0) return false;
  if (i < t.size() && (t[i] == 'e' || t[i] == 'E')) {
    ++i;
    if (i < t.size() && (t[i] == '+' || t[i] == '-')) ++i;
    std::size_t exp_digits = 0;
    while (i < t.size() && t[i] >= '0' && t[i] <= '9') ++i, ++exp_digits;
    if (exp_digits == 0) return false;
  }
  if (i != t.size()) return false;
  const char* b = t.data();
  if (*b == '+') ++b;  // from_chars does not take a leading '+'
  double v = 0.0;
  auto r = std::from_chars(b, t.data() + t.size(), v);
  if (r.ec != std::errc() || r.ptr != t.data() + t.size() || !std::isfinite(v)) return false;
  out = v;
  return true;
}

bool isReason(std::string_view t) {
  if (t.empty() || t.size() > 64) return false;
  for (char c : t) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-' || c == '.';
    if (!ok) return false;
  }
  return true;
}

}  // namespace

std::string formatPick(std::uint64_t seq, const Eigen::Isometry3d& T, double approach_mm) {
  std::string out = "PICK ";
  out.reserve(200);
  appendUint(out, seq);
  const Eigen::Matrix3d R = T.linear();
  const Eigen::Vector3d p = T.translation();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) appendNumber(out, R(r, c), 9);
    appendNumber(out, p[r], 6);
  }
  appendNumber(out, approach_mm, 6);
  out.push_back('\n');
  return out;
}

std::string formatHello(std::uint64_t seq, std::string_view session, std::string_view mac) {
  std::string out = "HELLO ";
  appendUint(out, seq);
  out.push_back(' ');
  appendUint(out, kProtocolVersion);
  out.push_back(' ');
  out.append(session);
  out.push_back(' ');
  out.append(mac);
  out.push_back('\n');
  return out;
}

std::string formatJournal(std::uint64_t seq, std::uint64_t pick_seq) {
  std::string out = "JOURNAL ";
  appendUint(out, seq);
  out.push_back(' ');
  appendUint(out, pick_seq);
  out.push_back('\n');
  return out;
}

std::string helloMac(std::string_view secret, std::string_view nonce, std::string_view session,
                     int version) {
  std::string msg;
  msg.append(nonce).push_back(' ');
  msg.append(session).push_back(' ');
  msg.append(std::to_string(version));
  unsigned char mac[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  if (HMAC(EVP_sha256(), secret.data(), static_cast<int>(secret.size()),
           reinterpret_cast<const unsigned char*>(msg.data()), msg.size(), mac, &len) == nullptr)
    return "";
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  for (unsigned int k = 0; k < len; ++k) {
    out.push_back(kHex[mac[k] >> 4]);
    out.push_back(kHex[mac[k] & 15]);
  }
  return out;
}

std::string formatHeartbeat(std::uint64_t seq) {
  std::string out = "HEARTBEAT ";
  appendUint(out, seq);
  out.push_back('\n');
  return out;
}

std::string formatStatus(std::uint64_t seq) {
  std::string out = "STATUS ";
  appendUint(out, seq);
  out.push_back('\n');
  return out;
}

bool validSession(std::string_view s) {
  if (s.empty() || s.size() > 16) return false;
  for (char c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-' || c == '.';
    if (!ok) return false;
  }
  return true;
}

std::optional<ControllerMsg> parseControllerLine(std::string_view line) {
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  if (line.size() > kMaxLine) return std::nullopt;
  for (char c : line) {
    const auto u = static_cast<unsigned char>(c);
    if (!(u == '\t' || (u >= 0x20 && u <= 0x7E))) return std::nullopt;
  }
  const auto t = tokens(line);
  if (t.size() < 2) return std::nullopt;
  ControllerMsg m;
  const std::string_view kw = t[0];
  if (!parseSeq(t[1], m.seq, true)) return std::nullopt;
  const std::size_t n = t.size();
  if (kw == "HELLO") {
    // HELLO seq version name
    if (n != 4 || t[2].size() > 4) return std::nullopt;
    std::uint64_t v = 0;
    if (!parseSeq(t[2], v, false) || !isReason(t[3])) return std::nullopt;
    m.type = MsgType::Hello;
    m.version = static_cast<int>(v);
    m.text = std::string(t[3]);
  } else if (kw == "ACK") {
    // ACK seq P<n>
    if (n != 3 || t[2].size() < 2 || t[2][0] != 'P') return std::nullopt;
    std::uint64_t pv = 0;
    if (!parseSeq(t[2].substr(1), pv, true)) return std::nullopt;
    m.type = MsgType::Ack;
    m.text = std::string(t[2]);
  } else if (kw == "NAK" || kw == "FAILED") {
    if (n != 3 || !isReason(t[2])) return std::nullopt;
    m.type = kw == "NAK" ? MsgType::Nak : MsgType::Failed;
    m.text = std::string(t[2]);
  } else if (kw == "PICKED" || kw == "CLEAR" || kw == "PLACED") {
    if (n != 2) return std::nullopt;
    m.type = kw == "PICKED" ? MsgType::Picked : kw == "CLEAR" ? MsgType::Clear : MsgType::Placed;
  } else if (kw == "HEARTBEAT") {
    if (n != 2) return std::nullopt;
    m.type = MsgType::Heartbeat;
  } else if (kw == "STATUS") {
    if (n != 5 || !parseField(t[2], "pending=", m.pending) ||
        !parseField(t[3], "active=", m.active) || !parseField(t[4], "queued=", m.queued))
      return std::nullopt;
    m.type = MsgType::Status;
  } else if (kw == "CHALLENGE") {
    // CHALLENGE 0 <32 hex digits>
    if (n != 3 || m.seq != 0 || t[2].size() != 32) return std::nullopt;
    for (char c : t[2])
      if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return std::nullopt;
    m.type = MsgType::Challenge;
    m.text = std::string(t[2]);
  } else if (kw == "JOURNAL") {
    // JOURNAL seq pick_seq fate [reason]
    if (n < 4 || n > 5 || !parseSeq(t[2], m.pick_seq, false) || !isReason(t[3]))
      return std::nullopt;
    if (n == 5 && !isReason(t[4])) return std::nullopt;
    m.type = MsgType::Journal;
    m.text = std::string(t[3]);
    if (n == 5) m.reason = std::string(t[4]);
  } else if (kw == "POSE") {
    if (n != 15 || t[2] != "P500") return std::nullopt;
    for (int k = 0; k < 12; ++k)
      if (!parseNumber(t[3 + k], m.pose[k])) return std::nullopt;
    m.type = MsgType::Pose;
  } else {
    return std::nullopt;
  }
  return m;
}

}  // namespace binpick::line
