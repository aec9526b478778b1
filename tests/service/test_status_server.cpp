// The status server under clients that do not play along: idle connections, requests that never
// finish (slowloris), floods from one address, and the bind rules of the config. The server must
// go on answering /status and /healthz to everyone else.
#include <gtest/gtest.h>

#include "core/config_io.hpp"
#include "service/service.hpp"
#include "support/slow_clients.hpp"

// after Eigen: httplib brings <resolv.h>, whose `_res` macro breaks Eigen's headers
#include <httplib.h>

#include <atomic>
#include <chrono>
#include <thread>

namespace {

using namespace std::chrono_literals;
using binpick::ServiceConfig;
using binpick::StatusServer;
using binpick::testing::connectFrom;
using binpick::testing::peerClosed;
using binpick::testing::SlowClients;
using Clock = std::chrono::steady_clock;

StatusServer::Handlers handlers() {
  StatusServer::Handlers h;
  h.status_json = [] { return std::string(R"({"state":"running"})"); };
  h.health = [] { return std::string(); };
  return h;
}

ServiceConfig onAnyPort() {
  ServiceConfig c;
  c.port = 0;
  return c;
}

/// GET `path` from 127.0.0.1:port through a fresh connection; the status (0: no answer within
/// the bound, which is far beyond anything a served request takes).
int get(int port, const std::string& path, const std::string& source = "127.0.0.1") {
  httplib::Client http("127.0.0.1", port);
  http.set_interface(source);  // as from this loopback address
  http.set_connection_timeout(10s);
  http.set_read_timeout(10s);
  const auto r = http.Get(path);
  return r ? r->status : 0;
}

TEST(StatusServer, ThreeHundredSlowClientsDoNotStarveStatusOrHealthz) {
  ServiceConfig c = onAnyPort();
  c.client_timeout_s = 30;  // the slow clients must stay for the whole test
  StatusServer server(handlers());
  const int port = server.start(c);
  // 300 never-finished requests from 20 addresses, 15 each (below the per-address limit of 16)
  SlowClients slow(port, 300, 15, 10);
  ASSERT_EQ(slow.connected(), 300);
  slow.dribble();
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(get(port, "/status"), 200) << "round " << i;
    EXPECT_EQ(get(port, "/healthz"), 200) << "round " << i;
    slow.dribble();
  }
  // they were held, not refused: the server kept every one of them open meanwhile
  EXPECT_EQ(slow.closedByServer(), 0);
}

TEST(StatusServer, AnIdleConnectionIsClosedAfterTheClientTimeout) {
  ServiceConfig c = onAnyPort();
  c.client_timeout_s = 1;
  StatusServer server(handlers());
  const int port = server.start(c);
  const int idle = connectFrom("127.0.0.1", port);
  ASSERT_GE(idle, 0);
  SlowClients stalled(port, 1, 1, 2);  // a request that stops half way
  ASSERT_EQ(stalled.connected(), 1);
  EXPECT_TRUE(peerClosed(idle, 30000)) << "an idle connection stayed open";
  const auto until = Clock::now() + 30s;
  while (stalled.closedByServer() == 0 && Clock::now() < until) std::this_thread::sleep_for(50ms);
  EXPECT_EQ(stalled.closedByServer(), 1) << "a stalled request stayed open";
  ::close(idle);
}

TEST(StatusServer, OneAddressHoldsAtMostItsLimitAndOthersAreServed) {
  ServiceConfig c = onAnyPort();
  c.client_timeout_s = 30;
  c.max_clients_per_address = 4;
  StatusServer server(handlers());
  const int port = server.start(c);
  auto held = std::make_unique<SlowClients>(port, 4, 4, 5);  // 127.0.0.5 x 4: its limit
  ASSERT_EQ(held->connected(), 4);
  // the first four are served as slow clients; make sure the server has accepted them
  EXPECT_EQ(get(port, "/status", "127.0.0.6"), 200);
  const int fifth = connectFrom("127.0.0.5", port);
  ASSERT_GE(fifth, 0);  // the kernel accepts; the server closes it at once
  EXPECT_TRUE(peerClosed(fifth, 30000)) << "a fifth connection from one address was kept";
  ::close(fifth);
  EXPECT_EQ(get(port, "/healthz", "127.0.0.6"), 200);  // another address is not affected
  EXPECT_EQ(held->closedByServer(), 0);
  held.reset();  // the four go: the address is served again
  const auto until = Clock::now() + 30s;
  int status = 0;
  while ((status = get(port, "/status", "127.0.0.5")) != 200 && Clock::now() < until)
    std::this_thread::sleep_for(50ms);
  EXPECT_EQ(status, 200);
}

TEST(StatusServer, ServesGetAndHeadOnlyAndNamesUnknownPaths) {
  StatusServer server(handlers());
  const int port = server.start(onAnyPort());
  httplib::Client http("127.0.0.1", port);
  http.set_read_timeout(10s);
  auto r = http.Head("/status");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  r = http.Post("/status", "x", "text/plain");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 405);
  EXPECT_EQ(r->get_header_value("Allow"), "GET, HEAD");
  r = http.Get("/nothing");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 404);
  r = http.Get("/frame.png");  // no frame handler: no frame yet
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 404);
}

TEST(StatusServer, AHandlerThatThrowsIsA500NotACrash) {
  StatusServer::Handlers h = handlers();
  h.status_json = []() -> std::string { throw std::runtime_error("cell gone"); };
  StatusServer server(h);
  const int port = server.start(onAnyPort());
  httplib::Client http("127.0.0.1", port);
  const auto r = http.Get("/status");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 500);
  EXPECT_NE(r->body.find("cell gone"), std::string::npos);
  EXPECT_EQ(get(port, "/healthz"), 200);
}

TEST(StatusServer, ABusyPortIsAnErrorNamingTheAddressAndKeys) {
  StatusServer first(handlers());
  ServiceConfig c = onAnyPort();
  c.port = first.start(onAnyPort());
  StatusServer second(handlers());
  try {
    second.start(c);
    FAIL() << "bound a port already in use";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("127.0.0.1:" + std::to_string(c.port)), std::string::npos) << what;
    EXPECT_NE(what.find("service.port"), std::string::npos) << what;
  }
}

TEST(StatusServer, ServesOnIpv6Loopback) {
  ServiceConfig c = onAnyPort();
  c.bind = "::1";
  StatusServer server(handlers());
  int port = 0;
  try {
    port = server.start(c);
  } catch (const std::runtime_error& e) {
    GTEST_SKIP() << "no IPv6 loopback here: " << e.what();
  }
  httplib::Client http("::1", port);
  const auto r = http.Get("/status");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
}

TEST(ServiceConfig, LoopbackIsThisPcOnly) {
  using binpick::isLoopbackAddress;
  for (const char* a : {"127.0.0.1", "127.1.2.3", "::1", "::ffff:127.0.0.1", "localhost"})
    EXPECT_TRUE(isLoopbackAddress(a)) << a;
  for (const char* a :
       {"0.0.0.0", "::", "10.0.0.5", "192.168.1.20", "cellpc", "::ffff:10.0.0.1", "128.0.0.1"})
    EXPECT_FALSE(isLoopbackAddress(a)) << a;
}

TEST(ServiceConfig, BeyondLoopbackNeedsExposeAndLimitsMustFit) {
  const auto load = [](const std::string& yaml) {
    ServiceConfig c;
    binpick::applyConfig(YAML::Load(yaml), c, "service.yaml");
    return c;
  };
  const auto refused = [&](const std::string& yaml, const std::string& key) {
    try {
      (void)load(yaml);
      ADD_FAILURE() << "accepted: " << yaml;
    } catch (const binpick::ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("'" + key + "'"), std::string::npos) << e.what();
    }
  };
  refused("bind: 0.0.0.0", "bind");
  refused("bind: 10.0.0.5", "bind");
  refused("bind: cellpc", "bind");
  refused("bind: ''", "bind");
  refused("max_clients: 8\nmax_clients_per_address: 9", "max_clients_per_address");
  refused("client_timeout_s: 0", "client_timeout_s");
  EXPECT_TRUE(load("bind: 0.0.0.0\nexpose: true").expose);
  EXPECT_EQ(load("bind: 0.0.0.0\nport: -1").bind, "0.0.0.0");  // off: nothing is served
  EXPECT_EQ(load("bind: ::1").bind, "::1");
}

}  // namespace
