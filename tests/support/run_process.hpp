#pragma once
/// \file run_process.hpp
/// Test helpers that run the built binary: one command to its end (`runCli`, test_cli and
/// test_teach), and `binpick run --config FILE` as a child process with its stderr on a pipe,
/// for the tests that drive the service from outside (test_cell_run, test_status_page). Need
/// BINPICK_BINARY defined to the binary's path.

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <regex>
#include <string>
#include <thread>
#include <utility>

namespace binpick::testing {

/// Runs `binpick ARGS` with stdout and stderr into `log`; returns (exit status, what it wrote).
inline std::pair<int, std::string> runCli(const std::string& args,
                                          const std::filesystem::path& log) {
  const int rc = std::system(
      (std::string(BINPICK_BINARY) + " " + args + " > " + log.string() + " 2>&1").c_str());
  std::ifstream in(log);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return {WEXITSTATUS(rc), text};
}

struct RunProcess {
  using Clock = std::chrono::steady_clock;
  pid_t pid = -1;
  int err = -1;
  std::string log;  ///< stderr so far

  explicit RunProcess(const std::filesystem::path& config) {
    int fds[2];
    if (pipe(fds) != 0) return;
    pid = fork();
    if (pid == 0) {
      dup2(fds[1], 2);
      close(fds[0]);
      close(fds[1]);
      execl(BINPICK_BINARY, BINPICK_BINARY, "run", "--config", config.c_str(), nullptr);
      _exit(127);
    }
    close(fds[1]);
    err = fds[0];
    fcntl(err, F_SETFL, O_NONBLOCK);
  }
  /// SIGTERM, up to 3 s to exit, then SIGKILL.
  ~RunProcess() {
    if (pid > 0) {
      kill(pid, SIGTERM);
      for (int i = 0; i < 300 && waitpid(pid, nullptr, WNOHANG) == 0; ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      kill(pid, SIGKILL);
      waitpid(pid, nullptr, 0);
    }
    if (err >= 0) close(err);
  }
  RunProcess(const RunProcess&) = delete;
  RunProcess& operator=(const RunProcess&) = delete;

  /// Appends what stderr has, waiting up to timeout_ms for the first bytes.
  void drain(int timeout_ms) {
    pollfd p{err, POLLIN, 0};
    char buf[4096];
    while (poll(&p, 1, timeout_ms) == 1) {
      const ssize_t n = read(err, buf, sizeof(buf));
      if (n <= 0) break;
      log.append(buf, static_cast<std::size_t>(n));
      timeout_ms = 0;
    }
  }
  /// Waits for a log line matching `re`; returns its first group ("" on timeout).
  std::string waitFor(const std::regex& re, std::chrono::milliseconds timeout) {
    const auto until = Clock::now() + timeout;
    std::smatch m;
    while (Clock::now() < until) {
      drain(50);
      if (std::regex_search(log, m, re)) return m.size() > 1 ? m[1].str() : m[0].str();
    }
    return "";
  }
  /// Waits for the exit; returns the wait status or -1 on timeout.
  int waitExit(std::chrono::milliseconds timeout) {
    const auto until = Clock::now() + timeout;
    while (Clock::now() < until) {
      int st = 0;
      if (waitpid(pid, &st, WNOHANG) == pid) {
        pid = -1;
        drain(0);
        return st;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return -1;
  }
};

}  // namespace binpick::testing
