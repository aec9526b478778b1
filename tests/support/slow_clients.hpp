#pragma once
// Loopback clients that starve an HTTP server the way a slowloris attack does: each connects from
// its own loopback source address (127.0.0.0/8 is loopback on Linux, so one host can be many
// "addresses"), sends a request line and a header but never the blank line that ends the headers,
// and then dribbles one more header byte whenever asked. Used by the status server's tests and
// its benchmark.

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <string>
#include <vector>

namespace binpick::testing {

/// A TCP connection to 127.0.0.1:`port` from `source` (an IPv4 loopback address); -1 on failure.
inline int connectFrom(const std::string& source, int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  sockaddr_in from{};
  from.sin_family = AF_INET;
  inet_pton(AF_INET, source.c_str(), &from.sin_addr);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(static_cast<uint16_t>(port));
  inet_pton(AF_INET, "127.0.0.1", &to.sin_addr);
  if (::bind(fd, reinterpret_cast<sockaddr*>(&from), sizeof from) != 0 ||
      ::connect(fd, reinterpret_cast<sockaddr*>(&to), sizeof to) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

/// Whether the peer closed `fd` (EOF or reset), waiting at most `wait_ms` for it.
inline bool peerClosed(int fd, int wait_ms) {
  pollfd p{fd, POLLIN, 0};
  if (::poll(&p, 1, wait_ms) <= 0) return false;
  char c;
  const ssize_t n = ::recv(fd, &c, 1, MSG_DONTWAIT | MSG_PEEK);
  return n == 0 || (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK);
}

class SlowClients {
 public:
  /// `count` clients, `per_address` from each of 127.0.0.`first_octet`, .`first_octet`+1, ...
  SlowClients(int port, int count, int per_address, int first_octet) {
    for (int i = 0; i < count; ++i) {
      const std::string source = "127.0.0." + std::to_string(first_octet + i / per_address);
      const int fd = connectFrom(source, port);
      if (fd < 0) continue;
      const std::string start = "GET /status HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ";
      if (::send(fd, start.data(), start.size(), MSG_NOSIGNAL) !=
          static_cast<ssize_t>(start.size())) {
        ::close(fd);
        continue;
      }
      fds_.push_back(fd);
    }
  }
  ~SlowClients() {
    for (int fd : fds_) ::close(fd);
  }
  SlowClients(const SlowClients&) = delete;
  SlowClients& operator=(const SlowClients&) = delete;

  /// Connections that were opened and got their first bytes out.
  int connected() const { return static_cast<int>(fds_.size()); }
  /// One more byte of the never-ending header on every connection still open.
  void dribble() {
    for (int fd : fds_) (void)::send(fd, "a", 1, MSG_NOSIGNAL | MSG_DONTWAIT);
  }
  /// How many of them the server has closed so far.
  int closedByServer() const {
    int n = 0;
    for (int fd : fds_) n += peerClosed(fd, 0) ? 1 : 0;
    return n;
  }

 private:
  std::vector<int> fds_;
};

}  // namespace binpick::testing
