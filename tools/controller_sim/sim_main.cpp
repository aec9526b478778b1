// sim_main.cpp - binpick-controller-sim: the host build of the MotoPlus application (line
// protocol, robot_link/PROTOCOL.md), a job runner playing BINPICK.JBI, and HSES on UDP.
// Stops cleanly on SIGINT/SIGTERM.
#include <arpa/inet.h>
#include <pthread.h>
#include <signal.h>
#include <sys/stat.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>

#include "job_runner.hpp"
#include "sim_controller.hpp"

extern "C" {
#include "bp_config.h"
#include "bp_server.h"
#include "mp_host.h"
}

namespace {

void usage() {
  std::printf(
      "usage: binpick-controller-sim [options]\n"
      "  --port N             line protocol TCP port (default 11000, 0 = ephemeral)\n"
      "  --hses-port N        HSES UDP port (default 10040, 0 = ephemeral)\n"
      "  --bind ADDR          IPv4 address to bind (default 127.0.0.1)\n"
      "  --pick-ms N          approach + pick time (default 400)\n"
      "  --clear-ms N         retract and move out of the camera view (default 300)\n"
      "  --place-ms N         move to place and release (default 400)\n"
      "  --return-ms N        back to waiting (default 300)\n"
      "  --vacuum-ms N        valve on -> vacuum switch on (default 50)\n"
      "  --vacuum-timeout-ms N  WAIT IN#(1) timeout (default 1000)\n"
      "  --reach x0,x1,y0,y1,z0,z1   reachability box of the robot [mm]\n"
      "  --workspace x0,x1,y0,y1,z0,z1  the application's workspace box [mm]\n"
      "  --seed N             seed of the failure draw (default 1)\n"
      "  --fail-rate F        probability that a pick loses vacuum, 0..1 (default 0)\n"
      "  --heartbeat-ms N     controller HEARTBEAT period when idle (default 1000)\n"
      "  --secret-file FILE   the cell's shared secret for the HELLO challenge (16-128 bytes,\n"
      "                       readable by its owner only); without it every HELLO is refused\n"
      "  --config FILE        the controller's configuration file (motoplus/README.md),\n"
      "                       read before the other options, which override it\n"
      "  --pc-timeout-ms N    drop a signed-in PC silent this long (default 5000)\n"
      "  --verbose N          0 errors, 1 info (default), 2 every line\n"
      "  --hses-only          leave the MotoPlus application out: only the BINPICK job and\n"
      "                       HSES run, so an HSES client answers the job's events itself\n");
}

bool parse_int(const char* s, long lo, long hi, long* out) {
  char* end = nullptr;
  long v = std::strtol(s, &end, 10);
  if (end == s || *end != '\0' || v < lo || v > hi) return false;
  *out = v;
  return true;
}

bool parse_box(const char* s, double mn[3], double mx[3]) {
  double v[6];
  const char* p = s;
  for (int k = 0; k < 6; ++k) {
    char* end = nullptr;
    v[k] = std::strtod(p, &end);
    if (end == p) return false;
    p = end;
    if (k < 5) {
      if (*p != ',') return false;
      ++p;
    }
  }
  if (*p != '\0') return false;
  for (int k = 0; k < 3; ++k) {
    mn[k] = v[2 * k];
    mx[k] = v[2 * k + 1];
    if (!(mn[k] < mx[k])) return false;
  }
  return true;
}

/// The secret file must exist and be readable by its owner only (as ssh wants of a private key).
bool secret_file_private(const char* path) {
  struct stat st {};
  if (stat(path, &st) != 0) {
    std::fprintf(stderr, "--secret-file %s: %s\n", path, std::strerror(errno));
    return false;
  }
  if ((st.st_mode & (S_IRWXG | S_IRWXO)) != 0) {
    std::fprintf(stderr,
                 "--secret-file %s: readable by group or others (mode %03o): chmod 600 it\n", path,
                 static_cast<unsigned>(st.st_mode & 0777));
    return false;
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  using binpick::sim::JobConfig;
  long port = 11000, hses_port = 10040, verbose = 1, heartbeat = 1000;
  bool hses_only = false;
  std::string bind_addr = "127.0.0.1";
  JobConfig job;
  BP_CONFIG cfg;
  bpConfigDefaults(&cfg);
  long pc_timeout = -1;
  std::string secret_file;
  char err[256];
  for (int i = 1; i + 1 < argc; ++i)  // the configuration file first: the options override it
    if (std::string(argv[i]) == "--config") {
      if (bpConfigLoad(&cfg, argv[i + 1], err, sizeof(err)) != 0) {
        std::fprintf(stderr, "--config %s: %s\n", argv[i + 1], err);
        return 2;
      }
      heartbeat = cfg.heartbeatMs;
      verbose = cfg.verbose;
      port = cfg.port;
    }

  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    auto need = [&](const char* name) -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", name);
        std::exit(2);
      }
      return argv[++i];
    };
    long v = 0;
    bool ok = true;
    if (a == "--help" || a == "-h") {
      usage();
      return 0;
    } else if (a == "--port") {
      ok = parse_int(need("--port"), 0, 65535, &port);
    } else if (a == "--hses-port") {
      ok = parse_int(need("--hses-port"), 0, 65535, &hses_port);
    } else if (a == "--bind") {
      bind_addr = need("--bind");
    } else if (a == "--pick-ms") {
      ok = parse_int(need(a.c_str()), 0, 600000, &v);
      job.timings.pick_ms = static_cast<int>(v);
    } else if (a == "--clear-ms") {
      ok = parse_int(need(a.c_str()), 0, 600000, &v);
      job.timings.clear_ms = static_cast<int>(v);
    } else if (a == "--place-ms") {
      ok = parse_int(need(a.c_str()), 0, 600000, &v);
      job.timings.place_ms = static_cast<int>(v);
    } else if (a == "--return-ms") {
      ok = parse_int(need(a.c_str()), 0, 600000, &v);
      job.timings.return_ms = static_cast<int>(v);
    } else if (a == "--vacuum-ms") {
      ok = parse_int(need(a.c_str()), 0, 600000, &v);
      job.timings.vacuum_ms = static_cast<int>(v);
    } else if (a == "--vacuum-timeout-ms") {
      ok = parse_int(need(a.c_str()), 1, 600000, &v);
      job.timings.vacuum_timeout_ms = static_cast<int>(v);
    } else if (a == "--reach") {
      ok = parse_box(need("--reach"), job.reach.min, job.reach.max);
    } else if (a == "--workspace") {
      ok = parse_box(need("--workspace"), cfg.boxMin, cfg.boxMax);
    } else if (a == "--seed") {
      ok = parse_int(need("--seed"), 0, 0x7fffffffL, &v);
      job.seed = static_cast<std::uint64_t>(v);
    } else if (a == "--fail-rate") {
      char* end = nullptr;
      const char* s = need("--fail-rate");
      job.fail_rate = std::strtod(s, &end);
      ok = end != s && *end == '\0' && job.fail_rate >= 0.0 && job.fail_rate <= 1.0;
    } else if (a == "--heartbeat-ms") {
      ok = parse_int(need(a.c_str()), 10, 600000, &heartbeat);
    } else if (a == "--config") {
      (void)need("--config");  // read above
    } else if (a == "--secret-file") {
      secret_file = need("--secret-file");
    } else if (a == "--pc-timeout-ms") {
      ok = parse_int(need(a.c_str()), 100, 600000, &pc_timeout);
    } else if (a == "--hses-only") {
      hses_only = true;
    } else if (a == "--verbose") {
      ok = parse_int(need("--verbose"), 0, 2, &verbose);
    } else {
      std::fprintf(stderr, "unknown option %s\n", a.c_str());
      usage();
      return 2;
    }
    if (!ok) {
      std::fprintf(stderr, "bad value for %s\n", a.c_str());
      return 2;
    }
  }
  if (!secret_file.empty()) {
    if (!secret_file_private(secret_file.c_str())) return 2;
    if (bpConfigReadSecretFile(&cfg, secret_file.c_str(), err, sizeof(err)) != 0) {
      std::fprintf(stderr, "--secret-file %s: %s\n", secret_file.c_str(), err);
      return 2;
    }
  }
  if (pc_timeout > 0) cfg.pcTimeoutMs = static_cast<int>(pc_timeout);
  in_addr ia{};
  if (inet_pton(AF_INET, bind_addr.c_str(), &ia) != 1) {
    std::fprintf(stderr, "bad --bind address %s\n", bind_addr.c_str());
    return 2;
  }

  // Block the stop signals in every thread; main waits for them with sigtimedwait.
  sigset_t stop_set;
  sigemptyset(&stop_set);
  sigaddset(&stop_set, SIGINT);
  sigaddset(&stop_set, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_set, nullptr);
  signal(SIGPIPE, SIG_IGN);

  mpHostReset();
  binpick::sim::seed_controller_state();
  for (int k = 0; k < 3; ++k) {  // the job's box (D020..D025) is the application's
    mpHostSetD(BP_DVAR_BOX + 2 * k, std::lround(cfg.boxMin[k] * 1000.0));
    mpHostSetD(BP_DVAR_BOX + 2 * k + 1, std::lround(cfg.boxMax[k] * 1000.0));
  }
  cfg.port = static_cast<unsigned short>(port);
  cfg.bindAddr = ntohl(ia.s_addr);
  cfg.heartbeatMs = static_cast<int>(heartbeat);
  cfg.verbose = static_cast<int>(verbose);
  g_bpConfig = cfg;

  binpick::sim::HsesServer hses;
  if (!hses.start(bind_addr, static_cast<std::uint16_t>(hses_port))) {
    std::fprintf(stderr, "cannot bind HSES udp %s:%ld\n", bind_addr.c_str(), hses_port);
    return 1;
  }
  // In HSES mode only the INFORM job runs on the controller: the application would answer
  // the job's B011 events before the HSES client could see them.
  int bound = 0;
  if (!hses_only) {
    mpUsrRoot(0, 0, 0, 0, 0, 0, 0, 0, 0, 0);
    // wait until the server has bound its port (so scripts can read it from our first line)
    for (int k = 0; k < 200 && (bound = mpHostLastBoundPort()) == 0; ++k)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (!hses_only && bound == 0) {
    std::fprintf(stderr, "line protocol server did not bind %s:%ld\n", bind_addr.c_str(), port);
    bpServerRequestStop();
    mpHostJoinTasks();
    return 1;
  }
  binpick::sim::JobRunner runner(job);
  runner.start();
  std::printf("binpick-controller-sim: line tcp %s:%d hses udp %s:%u seed %llu fail-rate %.3f\n",
              bind_addr.c_str(), bound, bind_addr.c_str(), static_cast<unsigned>(hses.port()),
              static_cast<unsigned long long>(job.seed), job.fail_rate);
  std::fflush(stdout);

  timespec ts{0, 100 * 1000 * 1000};
  int sig = -1;
  while (sig < 0) sig = sigtimedwait(&stop_set, nullptr, &ts);

  runner.stop();
  if (!hses_only) {
    bpServerRequestStop();
    mpHostJoinTasks();
  }
  hses.stop();
  std::printf("binpick-controller-sim: signal %d, %llu picks taken, %llu placed, %llu failed\n", sig,
              static_cast<unsigned long long>(runner.picks_taken()),
              static_cast<unsigned long long>(runner.picks_placed()),
              static_cast<unsigned long long>(runner.picks_failed()));
  return 0;
}
