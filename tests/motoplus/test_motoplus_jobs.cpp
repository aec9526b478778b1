// INFORM jobs of motoplus/jobs: CRLF line endings, JBI section structure (docs/yaskawa.md
// "INFORM jobs"), labels and called jobs that exist, and the handshake numbers of bp_config.h.
#include <gtest/gtest.h>

#include <dirent.h>

#include <cstdio>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

extern "C" {
#include "bp_config.h"
}

namespace {

const std::string kDir = BINPICK_MP_JOBS_DIR;

std::string read_all(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::vector<std::string> jobs() {
  std::vector<std::string> names;
  DIR* d = opendir(kDir.c_str());
  if (!d) return names;
  while (dirent* e = readdir(d)) {
    std::string n = e->d_name;
    if (n.size() > 4 && n.substr(n.size() - 4) == ".JBI") names.push_back(n.substr(0, n.size() - 4));
  }
  closedir(d);
  return names;
}

std::vector<std::string> crlf_lines(const std::string& text) {
  std::vector<std::string> lines;
  size_t start = 0;
  while (start < text.size()) {
    size_t end = text.find("\r\n", start);
    if (end == std::string::npos) break;
    lines.push_back(text.substr(start, end - start));
    start = end + 2;
  }
  return lines;
}

TEST(MpJobs, BinpickAndItsCalleesExist) {
  auto names = jobs();
  std::set<std::string> set(names.begin(), names.end());
  EXPECT_TRUE(set.count("BINPICK"));
  EXPECT_TRUE(set.count("BP_EVWAIT"));
}

TEST(MpJobs, CrlfOnlyAndAscii) {
  for (const auto& name : jobs()) {
    std::string text = read_all(kDir + "/" + name + ".JBI");
    ASSERT_FALSE(text.empty()) << name;
    ASSERT_GE(text.size(), 2u);
    EXPECT_EQ(text.substr(text.size() - 2), "\r\n") << name << ": must end with CRLF";
    for (size_t k = 0; k < text.size(); ++k) {
      const unsigned char c = text[k];
      if (c == '\n') {
        EXPECT_TRUE(k > 0 && text[k - 1] == '\r') << name << ": bare LF at " << k;
      }
      if (c == '\r') {
        EXPECT_TRUE(k + 1 < text.size() && text[k + 1] == '\n') << name << ": bare CR";
      }
      EXPECT_TRUE(c == '\r' || c == '\n' || (c >= 0x20 && c < 0x7F)) << name << ": byte " << k;
    }
  }
}

TEST(MpJobs, SectionStructure) {
  const std::regex npos(R"(///NPOS \d+,\d+,\d+,\d+,\d+,\d+)");
  const std::regex date(R"(///DATE \d{4}/\d{2}/\d{2} \d{2}:\d{2})");
  const std::regex label(R"(\*([A-Z0-9_]{1,8}))");
  const std::regex jump(R"(JUMP \*([A-Z0-9_]+)( IF .*)?)");
  const std::regex call(R"(CALL JOB:([A-Z0-9_]+))");
  auto names = jobs();
  ASSERT_FALSE(names.empty());
  std::set<std::string> existing(names.begin(), names.end());
  for (const auto& name : names) {
    auto lines = crlf_lines(read_all(kDir + "/" + name + ".JBI"));
    ASSERT_GE(lines.size(), 9u) << name;
    EXPECT_EQ(lines[0], "/JOB") << name;
    EXPECT_EQ(lines[1], "//NAME " + name) << name;
    EXPECT_EQ(lines[2], "//POS") << name;
    EXPECT_TRUE(std::regex_match(lines[3], npos)) << name << ": " << lines[3];
    // no taught positions in these jobs: NPOS all zero, so //INST follows directly
    EXPECT_EQ(lines[3], "///NPOS 0,0,0,0,0,0") << name;
    EXPECT_EQ(lines[4], "//INST") << name;
    EXPECT_TRUE(std::regex_match(lines[5], date)) << name;
    size_t k = 6;
    bool attr = false, motion = false, group = false;
    while (k < lines.size() && lines[k].rfind("///", 0) == 0) {
      if (lines[k] == "///ATTR SC,RW") attr = true;
      if (lines[k] == "///GROUP1 RB1") group = true;
      ++k;
    }
    EXPECT_TRUE(attr) << name;
    ASSERT_LT(k, lines.size());
    EXPECT_EQ(lines[k], "NOP") << name << ": first instruction";
    EXPECT_EQ(lines.back(), "END") << name;
    std::set<std::string> labels, jumps;
    int nops = 0, ends = 0;
    for (size_t i = k; i < lines.size(); ++i) {
      const std::string& l = lines[i];
      EXPECT_EQ(l.rfind("/", 0), std::string::npos) << name << ": header line inside //INST";
      std::smatch m;
      if (l == "NOP") ++nops;
      if (l == "END") ++ends;
      if (l.rfind("MOV", 0) == 0) motion = true;
      if (std::regex_match(l, m, label)) {
        EXPECT_TRUE(labels.insert(m[1]).second) << l;
      }
      if (std::regex_match(l, m, jump)) jumps.insert(m[1]);
      if (std::regex_match(l, m, call)) {
        EXPECT_TRUE(existing.count(m[1])) << name << " calls " << m[1];
      }
    }
    EXPECT_EQ(nops, 1) << name;
    EXPECT_EQ(ends, 1) << name;
    for (const auto& j : jumps) EXPECT_TRUE(labels.count(j)) << name << ": JUMP to missing *" << j;
    EXPECT_EQ(motion, group) << name << ": a job with motion needs ///GROUP1, one without none";
  }
}

std::string var(const char* prefix, int n) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "%s%03d", prefix, n);
  return buf;
}

TEST(MpJobs, HandshakeMatchesApplication) {
  const std::string text = read_all(kDir + "/BINPICK.JBI");
  auto has = [&](const std::string& s) { return text.find(s) != std::string::npos; };
  const std::string ready = var("B", BP_BVAR_POSE_READY), ev = var("B", BP_BVAR_EVENT);
  EXPECT_TRUE(has("JUMP *TAKE IF " + ready + "=1"));
  EXPECT_TRUE(has("SET " + ready + " 0"));
  // the pose is copied before the flag is cleared, so the application may write the next one
  EXPECT_LT(text.find("SET " + var("P", BP_PVAR_JOB_PICK) + " " + var("P", BP_PVAR_PICK)),
            text.find("SET " + ready + " 0"));
  EXPECT_TRUE(has("SET " + var("P", BP_PVAR_JOB_APPR) + " " + var("P", BP_PVAR_APPROACH)));
  EXPECT_TRUE(has("MOVJ " + var("P", BP_PVAR_CLEAR)));
  EXPECT_TRUE(has("MOVJ " + var("P", BP_PVAR_PLACE)));
  for (int code : {BP_EV_PICKED, BP_EV_CLEAR, BP_EV_PLACED, BP_EV_FAIL_VACUUM})
    EXPECT_TRUE(has("SET " + ev + " " + std::to_string(code))) << code;
  EXPECT_TRUE(has("IN#(" + std::to_string(BP_IN_STOP - 9) + ")=ON"));       // stop input
  EXPECT_TRUE(has("WAIT IN#(" + std::to_string(BP_IN_VACUUM_OK - 9) + ")=ON"));
  EXPECT_TRUE(has("DOUT OT#(" + std::to_string(BP_OUT_VACUUM - 10009) + ") ON"));
  // order of one pick: approach, pick, vacuum, PICKED, retract, CLEAR, place, release, PLACED
  const std::vector<std::string> order = {"*TAKE", "MOVJ P507", "MOVL P506", "DOUT OT#(1) ON",
                                          "WAIT IN#(1)=ON", "SET B011 1", "MOVL P507",
                                          "MOVJ P505", "SET B011 2", "MOVJ P504",
                                          "DOUT OT#(1) OFF", "SET B011 3"};
  size_t at = 0;
  for (const auto& step : order) {
    size_t pos = text.find(step, at);
    ASSERT_NE(pos, std::string::npos) << "missing or out of order: " << step;
    at = pos + step.size();
  }
  // the workspace box D020..D025 is checked on both copies before the first motion
  const std::size_t first_move = text.find("MOVJ " + var("P", BP_PVAR_JOB_APPR));
  for (int pv : {BP_PVAR_JOB_PICK, BP_PVAR_JOB_APPR})
    for (int k = 1; k <= 3; ++k) {
      const std::size_t at = text.find("GETE D0" + std::to_string(BP_DVAR_SCRATCH) + " " +
                                       var("P", pv) + " (" + std::to_string(k) + ")");
      ASSERT_NE(at, std::string::npos) << pv << " " << k;
      EXPECT_LT(at, first_move);
    }
  for (int d = BP_DVAR_BOX; d < BP_DVAR_BOX + 6; ++d)
    EXPECT_TRUE(has("IF D0" + std::to_string(BP_DVAR_SCRATCH) + (d % 2 == 0 ? "<" : ">") + "D0" +
                    std::to_string(d)))
        << d;
  EXPECT_TRUE(has("SET " + ev + " " + std::to_string(BP_EV_FAIL_WORKSPACE)));
  const std::string evwait = read_all(kDir + "/BP_EVWAIT.JBI");
  EXPECT_NE(evwait.find("JUMP *DONE IF " + ev + "=0"), std::string::npos);
}

}  // namespace
