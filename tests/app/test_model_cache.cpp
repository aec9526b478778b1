// The model preparation cache: a model read from it is the model prepared, a change of the
// mesh or of a setting invalidates it, a bad file is ignored and rewritten, never a crash.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "app/app_config.hpp"
#include "app/model_cache.hpp"
#include "cloud/mesh.hpp"
#include "sim/synth.hpp"
#include "stages/localize.hpp"

using namespace binpick;
namespace fs = std::filesystem;

namespace {
std::string data(const std::string& f) { return std::string(BINPICK_TEST_DATA_DIR) + "/" + f; }

fs::path tmpDir(const std::string& name) {
  auto d = fs::temp_directory_path() / ("binpick_model_cache_" + std::to_string(::getpid())) / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string bytesOf(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

void writeBytes(const fs::path& p, const std::string& s) {
  std::ofstream(p, std::ios::binary | std::ios::trunc) << s;
}

LocalizeConfig bracketConfig() {
  return loadAppConfig(data("../../config/bin_bracket.yaml")).localize;
}

/// A coarse model, quick to prepare, for the tests that only check when the cache is used.
LocalizeConfig quickConfig() {
  LocalizeConfig c = bracketConfig();
  c.model.sample_spacing_mm = 2.0;
  c.ppf.sampling_fraction = 0.1;
  return c;
}

bool contains(const std::vector<std::string>& v, const std::string& part) {
  for (const auto& s : v)
    if (s.find(part) != std::string::npos) return true;
  return false;
}

template <class C>
void expectSameCloud(const C& a, const C& b, const char* what) {
  ASSERT_TRUE(a && b) << what;
  ASSERT_EQ(a->size(), b->size()) << what;
  EXPECT_EQ(0, std::memcmp(a->points.data(), b->points.data(),
                           a->size() * sizeof(typename C::element_type::PointType)))
      << what;
}

void expectSameLines(const PpfLines& a, const PpfLines& b) {
  EXPECT_EQ(a.points, b.points);
  EXPECT_EQ(a.directions, b.directions);
  EXPECT_EQ(a.face_a, b.face_a);
  EXPECT_EQ(a.face_b, b.face_b);
}

void expectSameEntries(const std::vector<PpfModel::Entry>& a,
                       const std::vector<PpfModel::Entry>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i)
    if (a[i].cell != b[i].cell || a[i].alpha != b[i].alpha) FAIL() << "entry " << i;
}

void expectSameModel(const Model& a, const Model& b) {
  EXPECT_EQ(a.name, b.name);
  expectSameCloud(a.points, b.points, "points");
  expectSameCloud(a.normals, b.normals, "normals");
  expectSameCloud(a.verify_points, b.verify_points, "verify points");
  expectSameCloud(a.verify_normals, b.verify_normals, "verify normals");
  ASSERT_EQ(a.polish_points != nullptr, b.polish_points != nullptr);
  if (a.polish_points) {
    expectSameCloud(a.polish_points, b.polish_points, "polish points");
    expectSameCloud(a.polish_normals, b.polish_normals, "polish normals");
  }
  expectSameLines(a.edges, b.edges);
  EXPECT_EQ(a.centroid, b.centroid);
  EXPECT_EQ(a.diameter, b.diameter);
  EXPECT_EQ(a.symmetry.name(), b.symmetry.name());
  EXPECT_EQ(a.symmetry.center, b.symmetry.center);
  EXPECT_EQ(a.symmetry.axis, b.symmetry.axis);
  EXPECT_EQ(a.nearest.cellSize(), b.nearest.cellSize());
  ASSERT_TRUE(a.mesh && b.mesh);
  EXPECT_EQ(a.mesh->vertices, b.mesh->vertices);
  EXPECT_EQ(a.mesh->triangles, b.mesh->triangles);
  ASSERT_TRUE(a.ppf && b.ppf);
  const PpfModel &p = *a.ppf, &q = *b.ppf;
  expectSameCloud(p.points, q.points, "PPF points");
  expectSameCloud(p.normals, q.normals, "PPF normals");
  ASSERT_EQ(p.to_local.size(), q.to_local.size());
  for (std::size_t i = 0; i < p.to_local.size(); ++i)
    ASSERT_EQ(p.to_local[i].matrix(), q.to_local[i].matrix()) << i;
  EXPECT_EQ(p.first, q.first);
  expectSameEntries(p.entries, q.entries);
  EXPECT_EQ(p.pairs, q.pairs);
  expectSameLines(p.edges, q.edges);
  EXPECT_EQ(p.edge_first, q.edge_first);
  expectSameEntries(p.edge_entries, q.edge_entries);
  EXPECT_EQ(p.edge_pairs, q.edge_pairs);
  EXPECT_EQ(p.distance_step, q.distance_step);
  EXPECT_EQ(p.diameter, q.diameter);
  EXPECT_EQ(p.symmetry.name(), q.symmetry.name());
  EXPECT_EQ(p.angle_bins, q.angle_bins);
  EXPECT_EQ(p.distance_cells, q.distance_cells);
  EXPECT_EQ(p.angle_cells, q.angle_cells);
  EXPECT_EQ(p.alpha_steps, q.alpha_steps);
  EXPECT_EQ(p.alpha_shift, q.alpha_shift);
}

struct Keys {
  std::array<std::uint8_t, 32> mesh, settings;
};
Keys keysOf(const std::string& mesh_file, const LocalizeConfig& c) {
  return {sha256(bytesOf(mesh_file)), sha256(modelSettingsText(c, Units::Millimetres))};
}
}  // namespace

// The model read back equals the one prepared, array for array, and localizes a synthetic bin
// to the same detections.
TEST(ModelCache, ModelFromTheCacheIsThePreparedOne) {
  const LocalizeConfig cfg = bracketConfig();
  const auto dir = tmpDir("same");
  const std::string cache = (dir / "bracket.model-cache").string();
  std::vector<std::string> w1, w2;
  const Model prepared = loadModelCached(data("bracket.stl"), Units::Millimetres, cfg, cache, &w1);
  ASSERT_TRUE(fs::exists(cache));
  EXPECT_FALSE(contains(w1, cache)) << "a missing cache is no warning";
  const std::string written = bytesOf(cache);
  const Model cached = loadModelCached(data("bracket.stl"), Units::Millimetres, cfg, cache, &w2);
  EXPECT_EQ(w1, w2);
  EXPECT_EQ(written, bytesOf(cache)) << "a cache hit does not rewrite the file";
  const Keys k = keysOf(data("bracket.stl"), cfg);
  std::string why;
  ASSERT_TRUE(readModelCache(cache, k.mesh, k.settings, cfg, "bracket.stl", &why)) << why;
  expectSameModel(prepared, cached);

  SynthConfig sc;
  sc.count = 4;
  sc.seed = 3;
  sc.downscale = 3;
  const SynthScene scene = synthesizeScene(loadMesh(data("bracket.stl")), sc);
  const LocalizeResult a = localize(scene.cloud, prepared, cfg);
  const LocalizeResult b = localize(scene.cloud, cached, cfg);
  ASSERT_GT(a.detections.size(), 0u);
  ASSERT_EQ(a.detections.size(), b.detections.size());
  for (std::size_t i = 0; i < a.detections.size(); ++i) {
    EXPECT_EQ(a.detections[i].T_cam_obj.matrix(), b.detections[i].T_cam_obj.matrix()) << i;
    EXPECT_EQ(a.detections[i].score, b.detections[i].score) << i;
  }
}

// Another setting or other mesh bytes (here only the STL header's text: the same geometry) make
// the file useless: it is ignored with a warning, and the model prepared again and rewritten.
TEST(ModelCache, ChangedSettingOrMeshInvalidatesIt) {
  const auto dir = tmpDir("invalidate");
  const fs::path mesh = dir / "bracket.stl";
  fs::copy_file(data("bracket.stl"), mesh);
  const std::string cache = (dir / "bracket.model-cache").string();
  const LocalizeConfig a = quickConfig();
  loadModelCached(mesh, Units::Millimetres, a, cache);
  ASSERT_TRUE(readModelCache(cache, keysOf(mesh, a).mesh, keysOf(mesh, a).settings, a, "x"));

  LocalizeConfig b = a;
  b.ppf.sampling_fraction = 0.1000001;  // beyond the digits a config dump shows
  EXPECT_NE(modelSettingsText(a, Units::Millimetres), modelSettingsText(b, Units::Millimetres));
  EXPECT_NE(modelSettingsText(a, Units::Millimetres), modelSettingsText(a, Units::Metres));
  EXPECT_NE(modelSettingsText(a, Units::Millimetres)
                .find("program=" + fs::read_symlink("/proc/self/exe").string() + " "),
            std::string::npos)
      << "the binary that prepares is part of the key";
  std::string why;
  EXPECT_FALSE(readModelCache(cache, keysOf(mesh, b).mesh, keysOf(mesh, b).settings, b, "x", &why));
  EXPECT_NE(why.find("other settings"), std::string::npos) << why;
  b.ppf.sampling_fraction = 0.12;
  std::vector<std::string> w;
  const Model mb = loadModelCached(mesh, Units::Millimetres, b, cache, &w);
  EXPECT_TRUE(contains(w, cache)) << "the warning names the file";
  EXPECT_NEAR(mb.ppf->distance_step, 0.12 * mb.diameter, 1e-9);
  EXPECT_TRUE(readModelCache(cache, keysOf(mesh, b).mesh, keysOf(mesh, b).settings, b, "x"))
      << "rewritten with the new settings";

  std::string stl = bytesOf(mesh);
  ASSERT_GT(stl.size(), 84u);
  ASSERT_NE(stl.rfind("solid", 0), 0u) << "a binary STL: its first 80 bytes are free text";
  stl[0] = stl[0] == 'X' ? 'Y' : 'X';
  writeBytes(mesh, stl);
  EXPECT_FALSE(readModelCache(cache, keysOf(mesh, b).mesh, keysOf(mesh, b).settings, b, "x", &why));
  EXPECT_NE(why.find("another mesh"), std::string::npos) << why;
  w.clear();
  loadModelCached(mesh, Units::Millimetres, b, cache, &w);
  EXPECT_TRUE(contains(w, cache));
  EXPECT_TRUE(readModelCache(cache, keysOf(mesh, b).mesh, keysOf(mesh, b).settings, b, "x"));
}

// Truncated, garbage, another format version, a flipped byte, an empty file: each is refused
// with its reason, and loadModelCached prepares the model and writes a good file.
TEST(ModelCache, BadFilesAreIgnoredAndRewritten) {
  const auto dir = tmpDir("bad");
  const std::string cache = (dir / "bracket.model-cache").string();
  const LocalizeConfig cfg = quickConfig();
  const Model good = loadModelCached(data("bracket.stl"), Units::Millimetres, cfg, cache);
  const std::string bytes = bytesOf(cache);
  const Keys k = keysOf(data("bracket.stl"), cfg);
  const auto refused = [&](const std::string& content) {
    writeBytes(cache, content);
    std::string why;
    EXPECT_FALSE(readModelCache(cache, k.mesh, k.settings, cfg, "bracket.stl", &why));
    return why;
  };
  EXPECT_NE(refused(bytes.substr(0, bytes.size() / 2)).find("truncated"), std::string::npos);
  EXPECT_NE(refused(bytes.substr(0, 50)).find("truncated"), std::string::npos);
  EXPECT_NE(refused("").find("truncated"), std::string::npos);
  EXPECT_NE(refused(std::string(5000, '\x5a')).find("not a model cache"), std::string::npos);
  std::string version = bytes;
  version[8] = static_cast<char>(version[8] + 1);
  EXPECT_NE(refused(version).find("format version"), std::string::npos);
  std::string flipped = bytes;
  flipped[bytes.size() / 3] = static_cast<char>(~flipped[bytes.size() / 3]);
  EXPECT_NE(refused(flipped).find("checksum"), std::string::npos);
  std::string longer = bytes + "more";
  EXPECT_NE(refused(longer).find("after the payload"), std::string::npos);

  writeBytes(cache, bytes.substr(0, bytes.size() - 7));
  std::vector<std::string> w;
  const Model again = loadModelCached(data("bracket.stl"), Units::Millimetres, cfg, cache, &w);
  EXPECT_TRUE(contains(w, cache)) << "the warning names the file";
  EXPECT_TRUE(contains(w, "truncated"));
  EXPECT_EQ(bytesOf(cache), bytes) << "rewritten as it was";
  expectSameModel(good, again);
}

// A folder that cannot be written: a warning, and the model all the same.
TEST(ModelCache, ReadOnlyFolderWorksWithoutACache) {
  const auto dir = tmpDir("readonly");
  // root writes into a folder without write permission: /proc takes no new files from anyone.
  const bool root = ::geteuid() == 0;
  const fs::path folder = root ? fs::path("/proc") : dir;
  if (!root) fs::permissions(dir, fs::perms::owner_read | fs::perms::owner_exec);
  const std::string cache = (folder / "bracket.model-cache").string();
  std::vector<std::string> w;
  const Model m =
      loadModelCached(data("bracket.stl"), Units::Millimetres, quickConfig(), cache, &w);
  if (!root) fs::permissions(dir, fs::perms::owner_all);
  EXPECT_TRUE(m.ppf && m.points->size() > 100);
  EXPECT_FALSE(fs::exists(cache));
  EXPECT_TRUE(contains(w, cache)) << "the warning names the file";
  EXPECT_TRUE(contains(w, "without a cache"));
}

// Where the file lives: part.cache, else beside the part profile, else nowhere; off with
// part.cache_enabled false; and never for a cloud model or the SHOT matcher.
TEST(ModelCache, WhereTheFileLives) {
  PartConfig part;
  EXPECT_EQ(modelCachePath(part, "", "/parts/ring.stl"), "");
  EXPECT_EQ(modelCachePath(part, "/cell/ring_part.yaml", "/parts/ring.stl"),
            "/cell/ring.model-cache");
  part.cache = "/var/cache/binpick";
  EXPECT_EQ(modelCachePath(part, "/cell/ring_part.yaml", "/parts/ring.stl"),
            "/var/cache/binpick/ring.model-cache");
  part.cache_enabled = false;
  EXPECT_EQ(modelCachePath(part, "/cell/ring_part.yaml", "/parts/ring.stl"), "");

  LocalizeConfig c = bracketConfig();
  EXPECT_TRUE(modelCacheable(data("bracket.stl"), c));
  EXPECT_FALSE(modelCacheable(data("pcl/milk.pcd"), c));
  c.matcher.method = "shot_hough";
  EXPECT_FALSE(modelCacheable(data("bracket.stl"), c));
}
