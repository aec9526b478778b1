// sim_controller.cpp - see sim_controller.hpp.
#include "sim_controller.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstring>

extern "C" {
#include "bp_config.h"
#include "hses.h"
#include "mp_host.h"
}

namespace binpick::sim {

void seed_controller_state() {
  MP_P_VAR_BUFF p;
  std::memset(&p, 0, sizeof(p));
  p.dtype = MP_ROBO_DTYPE;
  p.tool_no = 1;
  p.uf_no = 0;
  p.fig_ctrl = 0;
  mpHostSetP(BP_PVAR_AUX, &p);
  // place: X 400 Y 600 Z -200 mm, tool pointing down (Rx 180 deg); units um and 0.0001 deg
  MP_P_VAR_BUFF place = p;
  place.data[0] = 400000; place.data[1] = 600000; place.data[2] = -200000;
  place.data[3] = 1800000;
  mpHostSetP(BP_PVAR_PLACE, &place);
  MP_P_VAR_BUFF clear = p;
  clear.data[0] = 300000; clear.data[1] = 500000; clear.data[2] = 200000;
  clear.data[3] = 1800000;
  mpHostSetP(BP_PVAR_CLEAR, &clear);
  // P500 as the thesis printed it (docs/yaskawa.md "Reference vectors"): what 10030 sends
  MP_P_VAR_BUFF p500 = p;
  p500.data[0] = 513422; p500.data[1] = -147647; p500.data[2] = -445163;
  p500.data[3] = -1799952; p500.data[4] = 21; p500.data[5] = -999981;
  mpHostSetP(BP_PVAR_SENDPOSE, &p500);
  // the job's workspace box D020..D025 (0.001 mm): PROTOCOL.md's default box
  const long box[6] = {0, 1500000, -1000000, 1000000, -800000, 500000};
  for (int k = 0; k < 6; ++k) mpHostSetD(BP_DVAR_BOX + k, box[k]);
}

bool HsesServer::start(const std::string& addr, std::uint16_t port) {
  stop();
  fd_ = ::socket(AF_INET, SOCK_DGRAM, 0);
  if (fd_ < 0) return false;
  sockaddr_in sin{};
  sin.sin_family = AF_INET;
  sin.sin_port = htons(port);
  if (inet_pton(AF_INET, addr.c_str(), &sin.sin_addr) != 1 ||
      ::bind(fd_, reinterpret_cast<sockaddr*>(&sin), sizeof(sin)) != 0) {
    ::close(fd_);
    fd_ = -1;
    return false;
  }
  socklen_t len = sizeof(sin);
  getsockname(fd_, reinterpret_cast<sockaddr*>(&sin), &len);
  port_ = ntohs(sin.sin_port);
  stop_ = false;
  thread_ = std::thread([this] { run(); });
  return true;
}

void HsesServer::stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

void HsesServer::run() {
  std::uint8_t req[2048];
  std::uint8_t ans[HSES_MAX_PACKET];
  while (!stop_) {
    pollfd pfd{fd_, POLLIN, 0};
    int n = ::poll(&pfd, 1, 50);
    if (n <= 0) continue;
    sockaddr_in peer{};
    socklen_t plen = sizeof(peer);
    ssize_t got = ::recvfrom(fd_, req, sizeof(req), 0, reinterpret_cast<sockaddr*>(&peer), &plen);
    if (got <= 0) continue;
    std::size_t alen = hses_handle(req, static_cast<std::size_t>(got), ans, sizeof(ans));
    if (alen == 0) continue;
    ::sendto(fd_, ans, alen, 0, reinterpret_cast<sockaddr*>(&peer), plen);
    ++answered_;
  }
}

}  // namespace binpick::sim
