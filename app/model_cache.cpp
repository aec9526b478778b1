#include "app/model_cache.hpp"

#include <openssl/evp.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <type_traits>

#include "core/config_io.hpp"
#include "core/file_write.hpp"
#include "stages/model.hpp"

namespace binpick {

namespace {

namespace fs = std::filesystem;
using Digest = std::array<std::uint8_t, 32>;

constexpr char kMagic[8] = {'B', 'P', 'M', 'O', 'D', 'E', 'L', '\n'};
/// Raised whenever the payload's layout or the meaning of a field changes.
constexpr std::uint32_t kFormatVersion = 2;
/// magic, version, reserved, mesh SHA-256, settings SHA-256, payload size, payload SHA-256
constexpr std::size_t kHeaderBytes = 8 + 4 + 4 + 32 + 32 + 8 + 32;

/// A bad cache file: the reason, for the warning.
struct CacheError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Every key of a described struct as `dotted.key=value` lines, numbers with enough digits to
/// tell any two doubles apart (%.17g), so that no change of a setting maps to the same text.
class SettingsText {
 public:
  SettingsText(std::string& out, std::string prefix) : out_(out), prefix_(std::move(prefix)) {}

  template <class T, class R>
  void operator()(const char* key, T& value, const char*, const R&, const char*) {
    out_ += prefix_ + "." + key + "=" + encode(value) + "\n";
  }
  template <class S>
  void section(const char* key, S& sub, const char*) {
    SettingsText inner(out_, prefix_ + "." + key);
    describe(inner, sub);
  }
  template <class S>
  void list(const char* key, std::vector<S>& items, const char*) {
    out_ += prefix_ + "." + key + ".size=" + std::to_string(items.size()) + "\n";
    for (std::size_t i = 0; i < items.size(); ++i) {
      SettingsText inner(out_, prefix_ + "." + key + "[" + std::to_string(i) + "]");
      describe(inner, items[i]);
    }
  }

  static std::string number(double v) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    return buf;
  }

 private:
  template <class T>
  static std::string encode(const T& v) {
    if constexpr (std::is_same_v<T, Eigen::Vector3d>)
      return "[" + number(v.x()) + "," + number(v.y()) + "," + number(v.z()) + "]";
    else if constexpr (std::is_same_v<T, bool>)
      return v ? "true" : "false";
    else if constexpr (std::is_same_v<T, std::string>)
      return std::to_string(v.size()) + ":" + v;  // length first: no value can fake a line
    else if constexpr (std::is_floating_point_v<T>)
      return number(v);
    else
      return std::to_string(v);
  }
  std::string& out_;
  std::string prefix_;
};

template <class C>
void appendSettings(std::string& out, const char* prefix, const C& c) {
  SettingsText text(out, prefix);
  describe(text, const_cast<C&>(c));  // the visitor only reads
}

/// Appends plain values to the payload.
class Writer {
 public:
  std::string out;

  template <class T>
  void pod(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    out.append(reinterpret_cast<const char*>(&v), sizeof v);
  }
  void count(std::size_t n) { pod(static_cast<std::uint64_t>(n)); }
  template <class T>
  void array(const std::vector<T>& v) {
    static_assert(std::is_arithmetic_v<T>);
    count(v.size());
    out.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  void vec3(const Eigen::Vector3d& v) {
    for (int i = 0; i < 3; ++i) pod(v[i]);
  }
  void text(const std::string& s) {
    count(s.size());
    out.append(s);
  }
  void points(const CloudConstPtr& c) {
    count(c->size());
    for (const auto& p : *c) pod(std::array<float, 3>{p.x, p.y, p.z});
  }
  void normals(const NormalCloudConstPtr& c) {
    count(c->size());
    for (const auto& n : *c)
      pod(std::array<float, 4>{n.normal_x, n.normal_y, n.normal_z, n.curvature});
  }
  void vectors(const std::vector<Eigen::Vector3d>& v) {
    count(v.size());
    for (const auto& x : v) vec3(x);
  }
  void lines(const PpfLines& l) {
    vectors(l.points);
    vectors(l.directions);
    vectors(l.face_a);
    vectors(l.face_b);
  }
  void entries(const std::vector<PpfModel::Entry>& v) {
    count(v.size());
    for (const auto& e : v) {
      pod(e.cell);
      pod(e.alpha);
    }
  }
  void symmetry(const SymmetryGroup& g) {
    vec3(g.center);
    vec3(g.axis);
    pod(static_cast<std::int32_t>(g.order));
    pod(static_cast<std::uint8_t>(g.flip));
    vec3(g.flip_axis);
  }
};

/// Reads the payload back; every count is checked against the bytes left before anything is
/// allocated, and running past the end is an error, never a read beyond the buffer.
class Reader {
 public:
  Reader(const char* begin, const char* end) : p_(begin), end_(end) {}

  void raw(void* dst, std::size_t n) {
    if (n > left()) throw CacheError("truncated");
    std::memcpy(dst, p_, n);
    p_ += n;
  }
  template <class T>
  T pod() {
    static_assert(std::is_trivially_copyable_v<T>);
    T v;
    raw(&v, sizeof v);
    return v;
  }
  /// A count of elements of `bytes` each, no more than the bytes left hold.
  std::size_t count(std::size_t bytes) {
    const auto n = pod<std::uint64_t>();
    if (bytes > 0 && n > left() / bytes) throw CacheError("a count runs past the end of the file");
    return static_cast<std::size_t>(n);
  }
  template <class T>
  std::vector<T> array() {
    std::vector<T> v(count(sizeof(T)));
    raw(v.data(), v.size() * sizeof(T));
    return v;
  }
  Eigen::Vector3d vec3() {
    Eigen::Vector3d v;
    for (int i = 0; i < 3; ++i) v[i] = pod<double>();
    return v;
  }
  std::string text() {
    std::string s(count(1), '\0');
    raw(s.data(), s.size());
    return s;
  }
  CloudPtr points() {
    auto c = std::make_shared<Cloud>();
    c->resize(count(3 * sizeof(float)));
    for (auto& p : *c) {
      const auto a = pod<std::array<float, 3>>();
      p = Point(a[0], a[1], a[2]);
    }
    return c;
  }
  NormalCloudPtr normals() {
    auto c = std::make_shared<NormalCloud>();
    c->resize(count(4 * sizeof(float)));
    for (auto& n : *c) {
      const auto a = pod<std::array<float, 4>>();
      n = pcl::Normal(a[0], a[1], a[2], a[3]);
    }
    return c;
  }
  std::vector<Eigen::Vector3d> vectors() {
    std::vector<Eigen::Vector3d> v(count(3 * sizeof(double)));
    for (auto& x : v) x = vec3();
    return v;
  }
  PpfLines lines() {
    PpfLines l;
    l.points = vectors();
    l.directions = vectors();
    l.face_a = vectors();
    l.face_b = vectors();
    return l;
  }
  std::vector<PpfModel::Entry> entries() {
    std::vector<PpfModel::Entry> v(count(sizeof(std::uint32_t) + sizeof(std::uint16_t)));
    for (auto& e : v) {
      e.cell = pod<std::uint32_t>();
      e.alpha = pod<std::uint16_t>();
    }
    return v;
  }
  SymmetryGroup symmetry() {
    SymmetryGroup g;
    g.center = vec3();
    g.axis = vec3();
    g.order = pod<std::int32_t>();
    g.flip = pod<std::uint8_t>() != 0;
    g.flip_axis = vec3();
    return g;
  }
  std::size_t left() const { return static_cast<std::size_t>(end_ - p_); }

 private:
  const char* p_;
  const char* end_;
};

void require(bool ok, const char* what) {
  if (!ok) throw CacheError(std::string("inconsistent: ") + what);
}

/// One compressed-row table of PpfModel (first, entries, pairs) as buildPpfModel leaves it:
/// offsets rising from 0 to the entry count, every entry inside the accumulator.
void checkTable(const PpfModel& m, std::size_t cells, const std::vector<std::uint32_t>& first,
                const std::vector<PpfModel::Entry>& entries,
                const std::vector<std::uint32_t>& pairs) {
  require(first.size() == cells + 1 && pairs.size() == cells, "PPF table size");
  require(first.front() == 0 && first.back() == entries.size(), "PPF table offsets");
  for (std::size_t c = 0; c < cells; ++c) require(first[c] <= first[c + 1], "PPF table offsets");
  const std::uint64_t rows = static_cast<std::uint64_t>(m.points->size()) * m.angle_bins;
  for (const auto& e : entries)
    require(e.cell < rows && e.alpha < m.alpha_steps, "PPF table entry");
}

bool sameSize(const CloudConstPtr& p, const NormalCloudConstPtr& n) {
  return p && n && p->size() == n->size();
}

std::string payloadOf(const Model& m, const std::vector<std::string>& notes) {
  if (!m.ppf) throw std::invalid_argument("the model cache holds PPF models only");
  Writer w;
  w.count(notes.size());
  for (const auto& n : notes) w.text(n);
  w.points(m.points);
  w.normals(m.normals);
  w.points(m.verify_points);
  w.normals(m.verify_normals);
  w.pod(static_cast<std::uint8_t>(m.polish_points ? 1 : 0));
  if (m.polish_points) {
    w.points(m.polish_points);
    w.normals(m.polish_normals);
  }
  w.lines(m.edges);
  w.vec3(m.centroid);
  w.pod(m.diameter);
  w.symmetry(m.symmetry);
  w.symmetry(m.near_symmetry);

  const PpfModel& p = *m.ppf;
  w.points(p.points);
  w.normals(p.normals);
  w.count(p.to_local.size());
  for (const auto& T : p.to_local)
    for (int i = 0; i < 16; ++i) w.pod(T.matrix().data()[i]);
  w.array(p.first);
  w.entries(p.entries);
  w.array(p.pairs);
  w.lines(p.edges);
  w.array(p.edge_first);
  w.entries(p.edge_entries);
  w.array(p.edge_pairs);
  w.pod(p.distance_step);
  w.pod(p.diameter);
  w.symmetry(p.symmetry);
  for (const int v : {p.angle_bins, p.distance_cells, p.angle_cells, p.alpha_steps, p.alpha_shift})
    w.pod(static_cast<std::int32_t>(v));

  w.pod(static_cast<std::uint8_t>(m.mesh ? 1 : 0));
  if (m.mesh) {
    w.count(m.mesh->vertices.size());
    for (const auto& v : m.mesh->vertices) w.pod(std::array<float, 3>{v.x(), v.y(), v.z()});
    w.count(m.mesh->triangles.size());
    for (const auto& t : m.mesh->triangles) w.pod(std::array<std::int32_t, 3>{t.x(), t.y(), t.z()});
  }
  return std::move(w.out);
}

Model modelOf(Reader& r, const LocalizeConfig& config, const std::string& name,
              std::vector<std::string>& notes) {
  Model m;
  m.name = name;
  notes.resize(r.count(8));
  for (auto& n : notes) n = r.text();
  m.points = r.points();
  m.normals = r.normals();
  m.verify_points = r.points();
  m.verify_normals = r.normals();
  if (r.pod<std::uint8_t>() != 0) {
    m.polish_points = r.points();
    m.polish_normals = r.normals();
    require(sameSize(m.polish_points, m.polish_normals), "polish sample");
  }
  m.edges = r.lines();
  m.centroid = r.vec3();
  m.diameter = r.pod<double>();
  m.symmetry = r.symmetry();
  m.near_symmetry = r.symmetry();

  auto p = std::make_shared<PpfModel>();
  p->points = r.points();
  p->normals = r.normals();
  p->to_local.resize(r.count(16 * sizeof(double)));
  for (auto& T : p->to_local)
    for (int i = 0; i < 16; ++i) T.matrix().data()[i] = r.pod<double>();
  p->first = r.array<std::uint32_t>();
  p->entries = r.entries();
  p->pairs = r.array<std::uint32_t>();
  p->edges = r.lines();
  p->edge_first = r.array<std::uint32_t>();
  p->edge_entries = r.entries();
  p->edge_pairs = r.array<std::uint32_t>();
  p->distance_step = r.pod<double>();
  p->diameter = r.pod<double>();
  p->symmetry = r.symmetry();
  for (int* v :
       {&p->angle_bins, &p->distance_cells, &p->angle_cells, &p->alpha_steps, &p->alpha_shift})
    *v = r.pod<std::int32_t>();

  if (r.pod<std::uint8_t>() != 0) {
    auto mesh = std::make_shared<Mesh>();
    mesh->vertices.resize(r.count(3 * sizeof(float)));
    for (auto& v : mesh->vertices) {
      const auto a = r.pod<std::array<float, 3>>();
      v = Eigen::Vector3f(a[0], a[1], a[2]);
    }
    mesh->triangles.resize(r.count(3 * sizeof(std::int32_t)));
    for (auto& t : mesh->triangles) {
      const auto a = r.pod<std::array<std::int32_t, 3>>();
      for (int k = 0; k < 3; ++k)
        require(a[k] >= 0 && static_cast<std::size_t>(a[k]) < mesh->vertices.size(),
                "mesh triangle");
      t = Eigen::Vector3i(a[0], a[1], a[2]);
    }
    m.mesh = std::move(mesh);
  }
  require(r.left() == 0, "bytes after the payload");

  // What the rest of the pipeline relies on, as prepareModel and buildPpfModel leave it.
  require(sameSize(m.points, m.normals) && m.points->size() >= 10, "surface sample");
  require(sameSize(m.verify_points, m.verify_normals), "verification sample");
  for (const PpfLines* l : {&m.edges, &p->edges})
    require(l->directions.size() == l->size() &&
                (l->face_a.empty() || l->face_a.size() == l->size()) &&
                l->face_b.size() == l->face_a.size(),
            "edges");
  require(std::isfinite(m.diameter) && m.diameter > 0, "diameter");
  require(sameSize(p->points, p->normals) && !p->points->empty() &&
              p->to_local.size() == p->points->size(),
          "PPF sample");
  require(p->angle_bins >= 4 && p->angle_bins <= 360 && p->alpha_shift >= 0 &&
              p->alpha_shift < 16 && p->alpha_steps == (p->angle_bins << p->alpha_shift) &&
              p->distance_cells > 0 && p->angle_cells > 0 && p->distance_cells < (1 << 20) &&
              p->angle_cells < 1024 && std::isfinite(p->distance_step) && p->distance_step > 0,
          "PPF quantization");
  const std::uint64_t a = static_cast<std::uint64_t>(p->angle_cells);
  const std::uint64_t cells = static_cast<std::uint64_t>(p->distance_cells) * a * a * a;
  require(cells < (std::uint64_t{1} << 32), "PPF table size");
  checkTable(*p, cells, p->first, p->entries, p->pairs);
  if (!p->edge_first.empty() || !p->edge_entries.empty() || !p->edge_pairs.empty())
    checkTable(*p, cells, p->edge_first, p->edge_entries, p->edge_pairs);
  require(p->edge_entries.empty() || !p->edges.points.empty(), "PPF edge table");

  // Rebuilt: cheap next to sampling and filling the table (prepareModel does the same).
  m.ppf = std::move(p);
  m.tree = std::make_shared<pcl::search::KdTree<Point>>();
  m.tree->setInputCloud(m.points);
  m.nearest = PointIndex(m.points, 2.0 * config.icp.final_distance_mm);
  return m;
}

std::string readWhole(const std::string& file, bool& missing) {
  missing = false;
  std::error_code ec;
  if (!fs::exists(file, ec)) {
    missing = true;
    return {};
  }
  std::ifstream in(file, std::ios::binary);
  if (!in) throw CacheError("cannot be read");
  std::ostringstream os;
  os << in.rdbuf();
  if (in.bad()) throw CacheError("read error");
  return std::move(os).str();
}

}  // namespace

Digest sha256(const std::string& bytes) {
  Digest d{};
  unsigned int n = 0;
  if (EVP_Digest(bytes.data(), bytes.size(), d.data(), &n, EVP_sha256(), nullptr) != 1 ||
      n != d.size())
    throw std::runtime_error("SHA-256 failed (OpenSSL)");
  return d;
}

namespace {
/// The running program's file: its path, size and modification time. The preparation's code is
/// part of what shapes the model; a rebuilt or upgraded binary writes its own cache instead of
/// reading one that older code prepared (an installed binary keeps its time across restarts).
std::string programIdentity() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec) return "unknown";
  const auto size = fs::file_size(exe, ec);
  if (ec) return exe.string();
  const auto time = fs::last_write_time(exe, ec).time_since_epoch().count();
  return exe.string() + " " + std::to_string(size) + " " + std::to_string(ec ? 0 : time);
}
}  // namespace

std::string modelSettingsText(const LocalizeConfig& config, Units units) {
  std::string s = "format=" + std::to_string(kFormatVersion) + "\nbinpick=" BINPICK_VERSION "\n";
  s += "program=" + programIdentity() + "\n";
  s += "units_to_mm=" + SettingsText::number(toMillimetres(units)) + "\n";
  s += "localize.matcher.method=" + config.matcher.method + "\n";
  appendSettings(s, "localize.model", config.model);
  appendSettings(s, "localize.ppf", config.ppf);
  appendSettings(s, "localize.verify", config.verify);
  appendSettings(s, "localize.icp", config.icp);
  appendSettings(s, "localize.normals", config.normals);
  return s;
}

bool modelCacheable(const std::string& model_path, const LocalizeConfig& config) {
  return config.matcher.method == "ppf" && isMeshFile(model_path);
}

std::string modelCachePath(const PartConfig& part, const std::string& profile,
                           const std::string& model_path) {
  if (!part.cache_enabled) return "";
  fs::path dir = part.cache;
  if (dir.empty() && !profile.empty()) dir = fs::path(profile).parent_path();
  if (dir.empty() && !profile.empty()) dir = ".";
  if (dir.empty()) return "";
  return (dir / (fs::path(model_path).stem().string() + ".model-cache")).string();
}

namespace {
void writeCache(const std::string& file, const Model& model, const Digest& mesh_sha,
                const Digest& settings_sha, const std::vector<std::string>& notes) {
  const std::string payload = payloadOf(model, notes);
  Writer h;
  h.out.append(kMagic, sizeof kMagic);
  h.pod(kFormatVersion);
  h.pod(std::uint32_t{0});
  h.pod(mesh_sha);
  h.pod(settings_sha);
  h.count(payload.size());
  h.pod(sha256(payload));
  writeFileWhole(file, h.out + payload);
}
}  // namespace

void writeModelCache(const std::string& file, const Model& model, const Digest& mesh_sha,
                     const Digest& settings_sha) {
  writeCache(file, model, mesh_sha, settings_sha, {});
}

namespace {
std::optional<Model> readCache(const std::string& file, const Digest& mesh_sha,
                               const Digest& settings_sha, const LocalizeConfig& config,
                               const std::string& name, std::vector<std::string>& notes,
                               std::string* why) {
  try {
    bool missing = false;
    const std::string bytes = readWhole(file, missing);
    if (missing) {
      if (why) *why = "no such file";
      return std::nullopt;
    }
    if (bytes.size() < kHeaderBytes) throw CacheError("truncated header");
    Reader h(bytes.data(), bytes.data() + kHeaderBytes);
    char magic[sizeof kMagic];
    h.raw(magic, sizeof magic);
    if (std::memcmp(magic, kMagic, sizeof kMagic) != 0) throw CacheError("not a model cache");
    const auto version = h.pod<std::uint32_t>();
    if (version != kFormatVersion)
      throw CacheError("format version " + std::to_string(version) + ", expected " +
                       std::to_string(kFormatVersion));
    h.pod<std::uint32_t>();
    if (h.pod<Digest>() != mesh_sha) throw CacheError("made from another mesh");
    if (h.pod<Digest>() != settings_sha) throw CacheError("made with other settings");
    const auto size = h.pod<std::uint64_t>();
    const auto payload_sha = h.pod<Digest>();
    if (size != bytes.size() - kHeaderBytes)
      throw CacheError(size > bytes.size() - kHeaderBytes ? "truncated"
                                                          : "bytes after the payload");
    const std::string_view payload(bytes.data() + kHeaderBytes, bytes.size() - kHeaderBytes);
    Digest d{};
    unsigned int n = 0;
    if (EVP_Digest(payload.data(), payload.size(), d.data(), &n, EVP_sha256(), nullptr) != 1 ||
        d != payload_sha)
      throw CacheError("corrupt (checksum)");
    Reader r(payload.data(), payload.data() + payload.size());
    return modelOf(r, config, name, notes);
  } catch (const CacheError& e) {
    if (why) *why = e.what();
  } catch (const std::exception& e) {  // allocation and the like: still only a cache
    if (why) *why = e.what();
  }
  return std::nullopt;
}
}  // namespace

std::optional<Model> readModelCache(const std::string& file, const Digest& mesh_sha,
                                    const Digest& settings_sha, const LocalizeConfig& config,
                                    const std::string& name, std::string* why) {
  std::vector<std::string> notes;
  return readCache(file, mesh_sha, settings_sha, config, name, notes, why);
}

Model loadModelCached(const std::string& path, Units units, const LocalizeConfig& config,
                      const std::string& cache_file, std::vector<std::string>* warnings) {
  if (cache_file.empty() || !modelCacheable(path, config))
    return loadModel(path, units, config, warnings);
  std::string bytes;
  {
    std::ifstream in(path, std::ios::binary);
    std::ostringstream os;
    os << in.rdbuf();
    if (!in || in.bad()) return loadModel(path, units, config, warnings);  // its error names it
    bytes = std::move(os).str();
  }
  const Digest mesh_sha = sha256(bytes);
  const Digest settings_sha = sha256(modelSettingsText(config, units));
  const std::string name = fs::path(path).filename().string();
  std::vector<std::string> notes;
  std::string why;
  if (auto m = readCache(cache_file, mesh_sha, settings_sha, config, name, notes, &why)) {
    if (warnings) warnings->insert(warnings->end(), notes.begin(), notes.end());
    if (m->mesh) m->twin_turns = twinTurns(*m->mesh, m->symmetry, m->near_symmetry);
    return std::move(*m);
  }
  if (warnings && why != "no such file")
    warnings->push_back(cache_file + ": model cache ignored (" + why +
                        "); the model is prepared again and the cache rewritten");
  notes.clear();
  Model m = loadModel(path, units, config, &notes);
  if (warnings) warnings->insert(warnings->end(), notes.begin(), notes.end());
  try {
    writeCache(cache_file, m, mesh_sha, settings_sha, notes);
  } catch (const std::exception& e) {
    if (warnings)
      warnings->push_back(std::string(e.what()) + "; the model is used without a cache");
  }
  return m;
}

}  // namespace binpick
