// job_runner.cpp - see job_runner.hpp.
#include "job_runner.hpp"

#include <chrono>
#include <cstdio>
#include <random>

extern "C" {
#include "bp_config.h"
#include "mp_host.h"
}

namespace binpick::sim {

void JobRunner::start() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (thread_.joinable()) return;
    stop_ = false;
  }
  thread_ = std::thread([this] { run(); });
}

void JobRunner::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

bool JobRunner::stop_requested() {
  std::lock_guard<std::mutex> lock(mutex_);
  return stop_;
}

bool JobRunner::sleep_ms(int ms) {
  std::unique_lock<std::mutex> lock(mutex_);
  return !cv_.wait_for(lock, std::chrono::milliseconds(ms > 0 ? ms : 0), [this] { return stop_; });
}

bool JobRunner::post_event(int code) {
  mpHostSetB(BP_BVAR_EVENT, code);  // SET B011 n
  for (;;) {                        // BP_EVWAIT: *WAITACK JUMP *DONE IF B011=0 TIMER T=0.01
    int v = 0;
    mpHostGetB(BP_BVAR_EVENT, &v);
    if (v == 0) return true;
    if (!sleep_ms(config_.poll_ms)) return false;
  }
}

static void position_mm(int pvar, double out[3]) {
  MP_P_VAR_BUFF p;
  mpHostGetP(pvar, &p);
  for (int k = 0; k < 3; ++k) out[k] = static_cast<double>(p.data[k]) / 1000.0;  // um -> mm
}

/// The axis of the first target outside the box D020..D025 ("P501 X"), or nullptr. Names the
/// variables the PC wrote (P501, P502), whose copies P506, P507 the job checks.
static const char* outside_box(const MP_P_VAR_BUFF& pick, const MP_P_VAR_BUFF& appr) {
  static const char* const kNames[2][3] = {{"P501 X", "P501 Y", "P501 Z"},
                                           {"P502 X", "P502 Y", "P502 Z"}};
  long box[6];
  for (int k = 0; k < 6; ++k) mpHostGetD(BP_DVAR_BOX + k, &box[k]);
  const MP_P_VAR_BUFF* targets[2] = {&pick, &appr};
  for (int t = 0; t < 2; ++t)
    for (int k = 0; k < 3; ++k) {
      const long v = targets[t]->data[k];
      if (v < box[2 * k] || v > box[2 * k + 1]) return kNames[t][k];
    }
  return nullptr;
}

void JobRunner::run() {
  std::mt19937_64 rng(config_.seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const JobTimings& t = config_.timings;
  mpHostSetRunning(1);  // first: running() then implies the controller reports the job running
  running_ = true;
  mpHostSetIO(BP_OUT_VACUUM, 0);  // DOUT OT#(1) OFF
  while (!stop_requested()) {
    if (mpHostGetIO(BP_IN_STOP) == 1) break;  // JUMP *STOP IF IN#(2)=ON
    int ready = 0;
    mpHostGetB(BP_BVAR_POSE_READY, &ready);
    if (ready != 1) {  // JUMP *TAKE IF B010=1 / TIMER T=0.02
      if (!sleep_ms(config_.poll_ms)) break;
      continue;
    }
    MP_P_VAR_BUFF pick, appr;  // *TAKE: SET P506 P501, SET P507 P502, SET B010 0
    mpHostGetP(BP_PVAR_PICK, &pick);
    mpHostGetP(BP_PVAR_APPROACH, &appr);
    mpHostSetP(BP_PVAR_JOB_PICK, &pick);
    mpHostSetP(BP_PVAR_JOB_APPR, &appr);
    mpHostSetB(BP_BVAR_POSE_READY, 0);
    ++taken_;

    // GETE D019 P506 (k) / JUMP *OUTSIDE IF D019<D0xx ...: the job's workspace box
    const char* outside = outside_box(pick, appr);
    if (outside != nullptr) {
      char text[33];
      std::snprintf(text, sizeof(text), "%s OUTSIDE WORKSPACE", outside);
      mpSetAlarm(BP_ALM_WORKSPACE, text, 1);
      ++failed_;
      ++refused_;
      if (!post_event(BP_EV_FAIL_WORKSPACE) || !post_event(BP_EV_CLEAR)) break;
      continue;
    }
    double p_pick[3], p_appr[3];
    position_mm(BP_PVAR_JOB_PICK, p_pick);
    position_mm(BP_PVAR_JOB_APPR, p_appr);
    if (!config_.reach.contains(p_pick) || !config_.reach.contains(p_appr)) {
      char text[] = "SIM TARGET OUT OF REACH";
      mpSetAlarm(4400, text, 1);
      ++failed_;
      if (!post_event(BP_EV_FAIL_REACH) || !post_event(BP_EV_CLEAR)) break;
      continue;
    }
    const bool fail = uniform(rng) < config_.fail_rate;  // one draw per pick: deterministic

    if (!sleep_ms(t.pick_ms)) break;    // MOVJ P507, MOVL P506
    mpHostSetIO(BP_OUT_VACUUM, 1);      // DOUT OT#(1) ON
    if (!fail) {
      if (!sleep_ms(t.vacuum_ms)) break;
      mpHostSetIO(BP_IN_VACUUM_OK, 1);  // the switch sees vacuum
    }
    int waited = fail ? 0 : t.vacuum_ms;  // WAIT IN#(1)=ON T=1.00
    while (mpHostGetIO(BP_IN_VACUUM_OK) != 1 && waited < t.vacuum_timeout_ms) {
      if (!sleep_ms(config_.poll_ms)) break;
      waited += config_.poll_ms;
    }
    if (stop_requested()) break;
    if (mpHostGetIO(BP_IN_VACUUM_OK) != 1) {  // JUMP *NOVAC IF IN#(1)=OFF
      mpHostSetIO(BP_OUT_VACUUM, 0);          // *NOVAC: DOUT OT#(1) OFF
      ++failed_;
      if (!post_event(BP_EV_FAIL_VACUUM)) break;  // SET B011 4
      if (!sleep_ms(t.clear_ms)) break;           // MOVL P507, MOVJ P505
      if (!post_event(BP_EV_CLEAR)) break;        // SET B011 2
      continue;
    }
    if (!post_event(BP_EV_PICKED)) break;  // SET B011 1
    if (!sleep_ms(t.clear_ms)) break;      // MOVL P507, MOVJ P505
    if (!post_event(BP_EV_CLEAR)) break;   // SET B011 2
    if (!sleep_ms(t.place_ms)) break;      // MOVJ P504, TIMER T=0.20
    mpHostSetIO(BP_OUT_VACUUM, 0);         // DOUT OT#(1) OFF
    mpHostSetIO(BP_IN_VACUUM_OK, 0);       // part released
    if (!post_event(BP_EV_PLACED)) break;  // SET B011 3
    ++placed_;
    if (!sleep_ms(t.return_ms)) break;     // JUMP *WAITPOSE (next MOVJ starts from place)
  }
  mpHostSetIO(BP_OUT_VACUUM, 0);  // *STOP: DOUT OT#(1) OFF, END
  mpHostSetRunning(0);
  running_ = false;
}

}  // namespace binpick::sim
