// Bad input gets a clear message or an empty result, never a crash (also run under ASan/UBSan).
#include "app/app_config.hpp"
#include "cloud/cloud_io.hpp"
#include "cloud/mesh.hpp"
#include "app/model_io.hpp"

#include <gtest/gtest.h>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <iterator>
#include <string>
#include <vector>
#include <filesystem>
#include <fstream>

using namespace binpick;
namespace fs = std::filesystem;

namespace {
std::string data(const std::string& f) { return std::string(BINPICK_TEST_DATA_DIR) + "/" + f; }

fs::path tmp(const std::string& name) {
  auto d = fs::temp_directory_path() / ("binpick_bad_input_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d / name;
}

std::string messageOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

LocalizeConfig binConfig() { return loadAppConfig(data("../../config/bin_bracket.yaml")).localize; }
}  // namespace

TEST(BadInput, MissingFileIsNamed) {
  const auto msg = messageOf([] { loadCloud("/nonexistent/scene.pcd", Units::Millimetres, CloudRole::Scene); });
  EXPECT_NE(msg.find("/nonexistent/scene.pcd"), std::string::npos);
  EXPECT_NE(msg.find("no such file"), std::string::npos);
  EXPECT_NE(messageOf([] { loadMesh("/nonexistent/part.stl"); }).find("part.stl"), std::string::npos);
}

TEST(BadInput, EmptyFile) {
  const auto p = tmp("empty.pcd");
  std::ofstream(p).close();
  EXPECT_NE(messageOf([&] { loadCloud(p, Units::Millimetres, CloudRole::Scene); }).find("empty"),
            std::string::npos);
}

TEST(BadInput, TruncatedPcdIsRefused) {
  const auto src = data("pcl/milk_cartoon_all_small_clorox.pcd");
  for (double keep : {0.5, 0.95}) {
    const auto p = tmp("truncated.pcd");
    fs::copy_file(src, p, fs::copy_options::overwrite_existing);
    fs::resize_file(p, static_cast<std::uintmax_t>(fs::file_size(src) * keep));
    const auto msg = messageOf([&] { loadCloud(p, Units::Metres, CloudRole::Scene); });
    EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
  }
  // An ASCII PCD cut in the middle of its points.
  const auto p = tmp("truncated_ascii.pcd");
  std::ofstream(p) << "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 10\n"
                      "HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 10\nDATA ascii\n1 2 3\n4 5 6\n";
  EXPECT_FALSE(messageOf([&] { loadCloud(p, Units::Millimetres, CloudRole::Scene); }).empty());
}

// A header that promises more points than its file can hold is refused, naming the file, before
// anything is allocated for them (a 100-byte file promising 10^8 points would take gigabytes).
TEST(BadInput, HeaderCountsAreHeldAgainstTheFileSize) {
  const std::string head =
      "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 100000000\n"
      "HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 100000000\n";
  for (const std::string kind : {"ascii", "binary", "binary_compressed"}) {
    const auto p = tmp("lying_" + kind + ".pcd");
    std::ofstream(p, std::ios::binary) << head << "DATA " << kind << "\n"
                                       << (kind == "ascii" ? "1 2 3\n4 5 6\n"
                                                           : std::string(24, '\0'));
    const auto msg = messageOf([&] { loadCloud(p, Units::Millimetres, CloudRole::Scene); });
    EXPECT_NE(msg.find(p.string()), std::string::npos) << kind << ": " << msg;
    EXPECT_NE(msg.find("100000000 points"), std::string::npos) << kind << ": " << msg;
  }
  // The shipped clouds (binary_compressed) still load.
  EXPECT_GT(loadCloud(data("pcl/milk.pcd"), Units::Metres, CloudRole::Model)->size(), 10000u);
  EXPECT_GT(loadCloud(data("bin_bracket.pcd"), Units::Millimetres, CloudRole::Scene)->size(), 0u);
}

namespace {
/// A PLY/STL/PCD header whose counts its file cannot hold, and what the message must say.
struct LyingFile {
  std::string name, bytes, says;
};

std::string stlHeader(std::uint32_t count) {
  std::string h(80, ' ');
  h.replace(0, 7, "binpick");
  for (int i = 0; i < 4; ++i) h += static_cast<char>((count >> (8 * i)) & 0xff);
  return h;
}

std::vector<LyingFile> lyingFiles() {
  const std::string xyz = "property float x\nproperty float y\nproperty float z\n";
  const std::string pcd =
      "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 100000000\n"
      "HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 100000000\n";
  return {
      {"lying.pcd", pcd + "DATA ascii\n" + std::string(30000, '1'), "100000000 points"},
      {"lying_binary.pcd", pcd + "DATA binary\n" + std::string(30000, '\0'), "100000000 points"},
      // 2^64 - 2^33 + 1 points: the product of the two counts is beyond any allocation
      {"lying_wide.pcd",
       "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 4294967295\n"
       "HEIGHT 4294967295\nPOINTS 4294967295\nDATA ascii\n1 2 3\n",
       "18446744065119617025 points"},
      {"lying_cloud.ply",
       "ply\nformat ascii 1.0\nelement vertex 1000000000\n" + xyz + "end_header\n1 2 3\n",
       "1000000000 vertex"},
      {"lying_cloud_binary.ply",
       "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\n" + xyz + "end_header\n" +
           std::string(1200, '\0'),
       "4000000000 vertex"},
      {"lying_mesh.ply",
       "ply\nformat ascii 1.0\nelement vertex 3\n" + xyz +
           "element face 2000000000\nproperty list uchar int vertex_indices\nend_header\n"
           "0 0 0\n10 0 0\n0 10 0\n3 0 1 2\n",
       "2000000000 face"},
      {"lying.stl", stlHeader(100000000) + std::string(500, '\0'), "100000000 triangles"},
      {"lying_max.stl", stlHeader(4000000000u) + std::string(500, '\0'), "4000000000 triangles"},
  };
}

void loadAny(const fs::path& p) {
  if (p.extension() == ".stl" || p.filename().string().find("mesh") != std::string::npos)
    loadMesh(p);
  else
    loadCloud(p, Units::Millimetres, CloudRole::Scene);
}
}  // namespace

// Every count a header gives is held against the file's size (PCD POINTS and WIDTH x HEIGHT,
// PLY element counts, the binary STL triangle count): the error names the file and the count,
// where a bare std::bad_alloc or a quiet read of a short file was before.
TEST(BadInput, EveryHeaderCountIsHeldAgainstTheFileSize) {
  for (const auto& f : lyingFiles()) {
    SCOPED_TRACE(f.name);
    const auto p = tmp(f.name);
    std::ofstream(p, std::ios::binary) << f.bytes;
    const auto msg = messageOf([&] { loadAny(p); });
    EXPECT_NE(msg.find(p.string()), std::string::npos) << msg;
    EXPECT_NE(msg.find(f.says), std::string::npos) << msg;
    EXPECT_NE(msg.find("header that lies"), std::string::npos) << msg;
  }
  // What the check must not refuse: the shipped binary STL, the same with a header that starts
  // with "solid" (some exporters write it), an ASCII STL, an ASCII PLY mesh.
  const Mesh ring = loadMesh(data("parts/ring.stl"));
  std::ifstream in(data("parts/ring.stl"), std::ios::binary);
  std::string stl((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  stl.replace(0, 5, "solid");
  std::ofstream(tmp("solid_binary.stl"), std::ios::binary) << stl;
  EXPECT_EQ(loadMesh(tmp("solid_binary.stl")).triangles.size(), ring.triangles.size());
  std::ofstream(tmp("ascii.stl")) << "solid t\n"
                                     "facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 10 0 0\n"
                                     "vertex 0 10 0\nendloop\nendfacet\nendsolid t\n";
  EXPECT_EQ(loadMesh(tmp("ascii.stl")).triangles.size(), 1u);
  std::ofstream(tmp("mesh.ply")) << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                    "property float y\nproperty float z\nelement face 1\n"
                                    "property list uchar int vertex_indices\nend_header\n"
                                    "0 0 0\n10 0 0\n0 10 0\n3 0 1 2\n";
  EXPECT_EQ(loadMesh(tmp("mesh.ply")).triangles.size(), 1u);
}

// ... and before anything is allocated for them: with 512 MB of address space to spare (a
// 10^8-point header makes PCL's readHeader reserve 1.2 GB, 10^9 PLY vertices 12 GB) each is
// refused with its message, not std::bad_alloc. Run in a child process, whose limit is its own.
TEST(BadInput, LyingHeadersAllocateNothing) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer reserves terabytes of address space";
#else
  for (const auto& f : lyingFiles()) {
    SCOPED_TRACE(f.name);
    const auto p = tmp(f.name);
    std::ofstream(p, std::ios::binary) << f.bytes;
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      long pages = 0;
      std::ifstream("/proc/self/statm") >> pages;
      const rlim_t limit = static_cast<rlim_t>(pages) * ::sysconf(_SC_PAGESIZE) + (512ull << 20);
      const rlimit rl{limit, limit};
      ::setrlimit(RLIMIT_AS, &rl);
      const std::string msg = messageOf([&] { loadAny(p); });
      ::_exit(msg.find("header that lies") != std::string::npos ? 0 : 1);
    }
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "wait status " << status;
  }
#endif
}

TEST(BadInput, GarbageFileIsRefused) {
  const auto p = tmp("garbage.pcd");
  std::ofstream(p) << "this is not a point cloud\n\x01\x02\x03";
  EXPECT_FALSE(messageOf([&] { loadCloud(p, Units::Millimetres, CloudRole::Scene); }).empty());
}

TEST(BadInput, AllNaNCloudGivesEmptyResultWithReason) {
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, binConfig());
  auto nan = std::make_shared<Cloud>(64, 48, Point(NAN, NAN, NAN));
  const auto r = localize(nan, model, binConfig());
  EXPECT_TRUE(r.detections.empty());
  EXPECT_NE(r.reason.find("no finite points"), std::string::npos) << r.reason;
  const auto empty = localize(std::make_shared<Cloud>(), model, binConfig());
  EXPECT_TRUE(empty.detections.empty());
  EXPECT_FALSE(empty.reason.empty());
  const auto null = localize(nullptr, model, binConfig());
  EXPECT_FALSE(null.reason.empty());
}

TEST(BadInput, PartlyNaNAndInfCloudDoesNotCrash) {
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, binConfig());
  auto c = std::make_shared<Cloud>(80, 60, Point(0, 0, 900));
  for (std::size_t i = 0; i < c->size(); ++i) {
    auto& p = (*c)[i];
    p.x = static_cast<float>(i % 80) - 40.f;
    p.y = static_cast<float>(i / 80) - 30.f;
    if (i % 3 == 0) p.z = NAN;
    if (i % 7 == 0) p.x = INFINITY;
  }
  const auto r = localize(c, model, binConfig());
  EXPECT_TRUE(r.detections.empty());
}

TEST(BadInput, TruncatedGridAndSceneBehindTheCameraAreHandled) {
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, binConfig());
  auto grid = std::make_shared<Cloud>(80, 60, Point(0, 0, 900));
  grid->points.resize(1000);  // the header says 80 x 60, the list holds less
  const auto truncated = localize(grid, model, binConfig());
  EXPECT_TRUE(truncated.detections.empty());
  EXPECT_NE(truncated.reason.find("truncated"), std::string::npos) << truncated.reason;
  // A grid behind the camera (a sign error upstream): the pixel-window searches refuse it and
  // the k-d trees run; nothing is found, nothing crashes.
  auto behind = std::make_shared<Cloud>(80, 60);
  for (int v = 0; v < 60; ++v)
    for (int u = 0; u < 80; ++u) behind->at(u, v) = Point(0.5f * (u - 40), 0.5f * (v - 30), -900.f);
  LocalizeConfig cfg = binConfig();
  cfg.crop_box.enabled = false;
  cfg.plane.enabled = false;
  const auto r = localize(behind, model, cfg);
  EXPECT_TRUE(r.detections.empty());
}

TEST(BadInput, ModelLargerThanTheSceneFindsNothing) {
  // The bracket's scene is a 20 x 20 mm patch: far smaller than the part.
  const Model model = loadModel(data("bracket.stl"), Units::Millimetres, binConfig());
  auto c = std::make_shared<Cloud>();
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 40; ++j) c->push_back(Point(i * 0.5f, j * 0.5f, 900.f + 0.01f * i * j));
  const auto r = localize(c, model, binConfig());
  EXPECT_TRUE(r.detections.empty());
  EXPECT_FALSE(r.reason.empty());
}

TEST(BadInput, MetresDeclaredAsMillimetresWarnsAndFindsNothing) {
  std::vector<std::string> warnings;
  const auto scene = loadCloud(data("pcl/milk_cartoon_all_small_clorox.pcd"), Units::Millimetres,
                               CloudRole::Scene, &warnings);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("was it metres"), std::string::npos) << warnings[0];
  const auto milk = loadAppConfig(data("../../config/milk_m.yaml"));
  std::vector<std::string> mw;
  // The model in metres declared as mm has no usable descriptors at millimetre radii.
  const auto msg = messageOf([&] { loadModel(data("pcl/milk.pcd"), Units::Millimetres, milk.localize, &mw); });
  EXPECT_FALSE(msg.empty() && mw.empty());
}
