#include "cloud/cloud_io.hpp"

#include <pcl/common/common.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/conversions.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <functional>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "cloud/depth_image.hpp"
#include "cloud/ply_read.hpp"
#include "core/file_write.hpp"

namespace binpick {

Units parseUnits(const std::string& s) {
  if (s == "mm") return Units::Millimetres;
  if (s == "m") return Units::Metres;
  throw std::invalid_argument("unknown unit '" + s + "' (expected m or mm)");
}

double toMillimetres(Units u) { return u == Units::Metres ? 1000.0 : 1.0; }

std::vector<std::string> checkExtent(const Cloud& cloud, Units declared, CloudRole role,
                                     const std::string& name) {
  std::vector<std::string> warnings;
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(INFINITY), hi = -lo;
  std::size_t n = 0;
  for (const auto& p : cloud) {
    if (!pcl::isFinite(p)) continue;
    lo = lo.cwiseMin(p.getVector3fMap());
    hi = hi.cwiseMax(p.getVector3fMap());
    ++n;
  }
  if (n == 0) return warnings;
  const double extent_mm = (hi - lo).maxCoeff();
  const double in_unit = extent_mm / toMillimetres(declared);
  const char* unit = declared == Units::Metres ? "m" : "mm";
  const double lo_mm = 5.0;  // nothing binpick picks or sees is smaller
  const double hi_mm = role == CloudRole::Model ? 5000.0 : 50000.0;
  if (extent_mm < lo_mm || extent_mm > hi_mm) {
    char buf[320];
    std::snprintf(buf, sizeof buf,
                  "%s: extent %.4g %s is implausible for a %s declared in %s; was it %s? "
                  "(use --units %s)",
                  name.c_str(), in_unit, unit, role == CloudRole::Model ? "part model" : "scene",
                  unit, declared == Units::Metres ? "millimetres" : "metres",
                  declared == Units::Metres ? "mm" : "m");
    warnings.emplace_back(buf);
  }
  return warnings;
}

namespace {

using Wide = unsigned __int128;  // products of header counts that cannot overflow

std::string lowerExtension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  for (auto& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return ext;
}

std::string wideString(Wide v) {
  std::string s;
  do {
    s.insert(s.begin(), static_cast<char>('0' + static_cast<int>(v % 10)));
    v /= 10;
  } while (v != 0);
  return s;
}

/// A count from a header line; the error names the file and the line.
Wide headerCount(const std::string& name, const std::string& token, const std::string& line) {
  // PCL keeps every count in 32 bits; the cap also keeps the products below in 128 bits.
  if (token.empty() || token.find_first_not_of("0123456789") != std::string::npos ||
      token.size() > 10 || std::stoull(token) > 0xffffffffULL)
    throw std::runtime_error(name + ": bad count '" + token + "' in header line '" + line +
                             "' (a number from 0 to 4294967295)");
  return static_cast<Wide>(std::stoull(token));
}

/// Reads the header's lines up to and including the one `last` says ends it (at most 64 KiB):
/// the lines, and the byte offset of the data after them.
std::vector<std::string> headerLines(std::ifstream& in, const std::string& name,
                                     const std::function<bool(const std::string&)>& last,
                                     std::uintmax_t* data_offset, const char* kind) {
  std::vector<std::string> lines;
  std::uintmax_t offset = 0;
  for (std::string line; std::getline(in, line);) {
    offset += line.size() + 1;
    if (offset > 65536) break;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    lines.push_back(line);
    if (last(line)) {
      *data_offset = offset;
      return lines;
    }
  }
  throw std::runtime_error(name + ": not a readable " + kind + " file (no end of the header)");
}

std::vector<std::string> tokens(const std::string& line) {
  std::istringstream is(line);
  std::vector<std::string> t;
  for (std::string w; is >> w;) t.push_back(w);
  return t;
}

[[noreturn]] void headerLies(const std::string& name, const char* kind, std::uintmax_t size,
                             const std::string& counts, Wide need, bool at_least) {
  throw std::runtime_error(name + ": truncated " + kind + " or a header that lies (" +
                           std::to_string(size) + " bytes; the header's " + counts + " need " +
                           (at_least ? "at least " : "") + wideString(need) + ")");
}

void checkPcdHeader(const std::string& name, std::ifstream& in, std::uintmax_t size) {
  std::uintmax_t offset = 0;
  const auto lines = headerLines(
      in, name, [](const std::string& l) { return l.rfind("DATA", 0) == 0; }, &offset, "PCD");
  Wide width = 0, height = 1, points = 0, step = 0;
  std::size_t fields = 0;
  std::vector<Wide> sizes, counts;
  std::string data;
  for (const auto& line : lines) {
    const auto t = tokens(line);
    if (t.empty() || t[0][0] == '#') continue;
    const std::vector<std::string> rest(t.begin() + 1, t.end());
    if (t[0] == "FIELDS")
      fields = rest.size();
    else if (t[0] == "SIZE")
      for (const auto& v : rest) sizes.push_back(headerCount(name, v, line));
    else if (t[0] == "COUNT")
      for (const auto& v : rest) counts.push_back(headerCount(name, v, line));
    else if (t[0] == "WIDTH" && rest.size() == 1)
      width = headerCount(name, rest[0], line);
    else if (t[0] == "HEIGHT" && rest.size() == 1)
      height = headerCount(name, rest[0], line);
    else if (t[0] == "POINTS" && rest.size() == 1)
      points = headerCount(name, rest[0], line);
    else if (t[0] == "DATA" && rest.size() == 1)
      data = rest[0];
  }
  for (std::size_t i = 0; i < sizes.size(); ++i)
    step += sizes[i] * (i < counts.size() ? counts[i] : 1);
  points = std::max(points, width * height);
  const std::string what = wideString(points) + " points";
  const Wide have = size - std::min<std::uintmax_t>(size, offset);
  if (data == "binary") {  // the data must be all there
    if (points * step > have) headerLies(name, "PCD", size, what, offset + points * step, false);
  } else if (data == "ascii") {  // at least one digit and one separator per field
    if (points * 2 * fields > have)
      headerLies(name, "PCD", size, what, offset + points * 2 * fields, true);
  } else if (data == "binary_compressed") {
    // LZF (Lehmann's liblzf) codes at most 264 bytes in a 3-byte back reference, so the
    // compressed block (its two 4-byte sizes follow the header) expands at most 88x.
    if (8 + points * step / 88 > have)
      headerLies(name, "PCD", size, what, offset + 8 + points * step / 88, true);
  }
}

/// PLY scalar types and their sizes in bytes (Turk, "The PLY polygon file format").
constexpr std::pair<const char*, int> kPlyTypes[] = {
    {"char", 1},  {"uchar", 1},   {"int8", 1},   {"uint8", 1},  {"short", 2}, {"ushort", 2},
    {"int16", 2}, {"uint16", 2},  {"int", 4},    {"uint", 4},   {"int32", 4}, {"uint32", 4},
    {"float", 4}, {"float32", 4}, {"double", 8}, {"float64", 8}};

void checkPlyHeader(const std::string& name, std::ifstream& in, std::uintmax_t size) {
  std::uintmax_t offset = 0;
  const auto lines = headerLines(
      in, name, [](const std::string& l) { return l == "end_header"; }, &offset, "PLY");
  bool ascii = false;
  struct Element {
    std::string name;
    Wide count = 0, bytes = 0;  // bytes: the least one element takes in the file
  };
  std::vector<Element> elements;
  const auto typeBytes = [&](const std::string& type, const std::string& line) -> Wide {
    for (const auto& [n, bytes] : kPlyTypes)
      if (type == n) return static_cast<Wide>(bytes);
    throw std::runtime_error(name + ": unknown PLY type '" + type + "' in '" + line + "'");
  };
  for (const auto& line : lines) {
    const auto t = tokens(line);
    if (t.empty()) continue;
    if (t[0] == "format" && t.size() > 1) ascii = t[1] == "ascii";
    if (t[0] == "element" && t.size() == 3)
      elements.push_back({t[1], headerCount(name, t[2], line), 0});
    if (t[0] == "property" && !elements.empty()) {
      // ascii: one digit and one separator per value; binary: the type's size (a list: its
      // count alone, since a list may be empty)
      if (ascii)
        elements.back().bytes += 2;
      else if (t.size() >= 3 && t[1] == "list")
        elements.back().bytes += typeBytes(t[2], line);
      else if (t.size() >= 3)
        elements.back().bytes += typeBytes(t[1], line);
    }
  }
  Wide need = 0;
  std::string what;
  for (const auto& e : elements) {
    need += e.count * std::max<Wide>(e.bytes, 1);
    what += (what.empty() ? "" : ", ") + wideString(e.count) + " " + e.name;
  }
  if (need > size - std::min<std::uintmax_t>(size, offset))
    headerLies(name, "PLY", size, "element counts (" + what + ")", offset + need, true);
}

void checkStlHeader(const std::string& name, std::ifstream& in, std::uintmax_t size) {
  // Binary STL: 80-byte header, uint32 little-endian count, 50 bytes per facet. An ASCII STL
  // starts with "solid" and has no count; some binary exporters start with "solid" too, which
  // the size then tells apart.
  char head[84] = {};
  in.read(head, sizeof head);
  const bool solid = std::string(head, std::min<std::size_t>(5, size)) == "solid";
  if (size < 84) {
    if (solid) return;
    throw std::runtime_error(name + ": truncated binary STL (" + std::to_string(size) +
                             " bytes, less than its 84-byte header)");
  }
  const auto* c = reinterpret_cast<const unsigned char*>(head + 80);
  const Wide count = static_cast<Wide>(c[0]) | static_cast<Wide>(c[1]) << 8 |
                     static_cast<Wide>(c[2]) << 16 | static_cast<Wide>(c[3]) << 24;
  const Wide need = 84 + 50 * count;
  if (solid && need != size) return;  // ASCII
  if (need > size)
    headerLies(name, "binary STL", size, wideString(count) + " triangles", need, false);
}

}  // namespace

void checkHeaderCounts(const std::filesystem::path& path) {
  const std::string name = path.string();
  const std::string ext = lowerExtension(path);
  if (ext != ".pcd" && ext != ".ply" && ext != ".stl") return;
  std::error_code ec;
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  if (ec) throw std::runtime_error(name + ": cannot read its size (" + ec.message() + ")");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(name + ": cannot open");
  if (ext == ".pcd")
    checkPcdHeader(name, in, size);
  else if (ext == ".ply")
    checkPlyHeader(name, in, size);
  else
    checkStlHeader(name, in, size);
}

bool isSceneFile(const std::filesystem::path& path) {
  const std::string ext = lowerExtension(path);
  return ext == ".pcd" || ext == ".ply" || isDepthImageFile(path);
}

namespace {

/// A point with an infinite coordinate, or NaN in some coordinates only, is no camera's: the
/// error names the file and the first such point.
void checkFinite(const Cloud& cloud, const std::string& name) {
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Point& p = cloud[i];
    const bool nx = std::isnan(p.x), ny = std::isnan(p.y), nz = std::isnan(p.z);
    if (nx && ny && nz) continue;  // no return
    if (std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z)) continue;
    std::ostringstream os;
    os << name << ": point " << i << " has a non-finite coordinate (" << p.x << " " << p.y << " "
       << p.z << "); only NaN NaN NaN (a pixel without return) is taken";
    throw std::runtime_error(os.str());
  }
}

std::string intrinsicsText(const Intrinsics& k) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "%dx%d, fx %.2f fy %.2f cx %.2f cy %.2f", k.width, k.height,
                k.fx, k.fy, k.cx, k.cy);
  return buf;
}

}  // namespace

CloudPtr loadCloud(const std::filesystem::path& path, Units units, CloudRole role,
                   std::vector<std::string>* warnings, const SceneGridConfig& grid,
                   std::optional<Intrinsics>* intrinsics) {
  const std::string name = path.string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw std::runtime_error(name + ": no such file");
  if (std::filesystem::file_size(path, ec) == 0) throw std::runtime_error(name + ": file is empty");
  const std::string ext = lowerExtension(path);
  const auto given = givenIntrinsics(grid);
  if (intrinsics) intrinsics->reset();
  if (isDepthImageFile(path)) {
    if (role != CloudRole::Scene)
      throw std::runtime_error(name + ": a depth image is a scene, not a part model");
    if (!given)
      throw std::runtime_error(name + ": a depth image needs its camera's intrinsics "
                                      "(scene.grid fx fy cx cy width height)");
    CloudPtr cloud = loadDepthImage(path, *given, grid.depth_scale_mm);
    if (intrinsics) *intrinsics = given;
    if (warnings) {
      auto w = checkExtent(*cloud, Units::Millimetres, role, name);
      warnings->insert(warnings->end(), w.begin(), w.end());
    }
    return cloud;
  }
  if (ext != ".pcd" && ext != ".ply")
    throw std::runtime_error(name + ": unsupported cloud format '" + ext +
                             "' (PCD, PLY, or a PNG/TIFF depth image)");
  // Every count the header gives is held against the file's size before PCL allocates for it
  // (PCL trusts them, and its readHeader already reserves POINTS x point size), so a header that
  // lies cannot make it reserve gigabytes.
  checkHeaderCounts(path);
  const double s = toMillimetres(units);
  auto cloud = std::make_shared<Cloud>();
  int rc = -1;
  try {
    if (ext == ".pcd") {
      pcl::PCDReader reader;
      pcl::PCLPointCloud2 header;
      Eigen::Vector4f origin;
      Eigen::Quaternionf orientation;
      int version = 0, type = 0;
      unsigned int data_idx = 0;
      if (reader.readHeader(name, header, origin, orientation, version, type, data_idx) < 0)
        throw std::runtime_error(name + ": not a readable PCD file (bad header)");
      bool has_xyz = false;
      for (const auto& f : header.fields) has_xyz |= f.name == "x";
      if (!has_xyz) throw std::runtime_error(name + ": PCD has no x y z fields");
      rc = reader.read(name, *cloud);
      if (rc >= 0 && type == 0 &&
          cloud->size() != static_cast<std::size_t>(header.width) * header.height)
        throw std::runtime_error(name + ": truncated PCD (fewer points than the header says)");
      if (s != 1.0)
        for (auto& p : *cloud)
          p.getVector3fMap() = (p.getVector3fMap().cast<double>() * s).cast<float>();
    } else {
      cloud = readPlyVertices(path, s);
      rc = 0;
    }
  } catch (const std::bad_alloc&) {
    throw std::runtime_error(name + ": not enough memory for the points its header gives");
  } catch (const std::length_error& e) {
    throw std::runtime_error(name + ": the header's counts are beyond what can be held (" +
                             e.what() + ")");
  }
  if (rc < 0) throw std::runtime_error(name + ": could not be parsed as " + ext.substr(1));
  if (cloud->empty()) throw std::runtime_error(name + ": cloud has no points");
  checkFinite(*cloud, name);
  if (role == CloudRole::Scene) {
    if (!cloud->isOrganized()) {
      RegridResult r = regridCloud(*cloud, grid, name);
      if (warnings)
        warnings->push_back(
            name + ": unorganized scene of " + std::to_string(r.points) +
            " points put onto a camera grid of " + intrinsicsText(r.intrinsics) +
            (!r.estimated ? " from scene.grid"
             : r.how == GridEstimate::Lattice
                 ? " estimated from the points (they lie on a camera's pixel lattice)"
                 : " estimated from the points' spacing (on no pixel lattice: give scene.grid "
                   "for the camera's own grid)") +
            "; " + std::to_string(r.placed) + " pixels filled" +
            (r.hidden ? ", " + std::to_string(r.hidden) + " hidden points dropped" : ""));
      cloud = r.cloud;
      if (intrinsics) *intrinsics = r.intrinsics;
    } else if (given && given->width == static_cast<int>(cloud->width) &&
               given->height == static_cast<int>(cloud->height)) {
      if (intrinsics) *intrinsics = given;
    } else if (given && warnings) {
      warnings->push_back(name + ": scene.grid gives a " + std::to_string(given->width) + "x" +
                          std::to_string(given->height) + " image, the cloud is " +
                          std::to_string(cloud->width) + "x" + std::to_string(cloud->height) +
                          ": its intrinsics are estimated from the grid instead");
    }
  }
  if (warnings) {
    auto w = checkExtent(*cloud, units, role, name);
    warnings->insert(warnings->end(), w.begin(), w.end());
  }
  return cloud;
}

void savePcd(const pcl::PCLPointCloud2& blob, const std::filesystem::path& path,
             const Eigen::Vector4f& origin, const Eigen::Quaternionf& orientation) {
  std::ostringstream os;
  pcl::PCDWriter writer;
  if (writer.writeBinaryCompressed(os, blob, origin, orientation) < 0 || !os)
    throw std::runtime_error("cannot write '" + path.string() +
                             "': the cloud could not be encoded");
  writeFileWhole(path, os.str());
}

void saveCloud(const Cloud& cloud, const std::filesystem::path& path) {
  pcl::PCLPointCloud2 blob;
  pcl::toPCLPointCloud2(cloud, blob);
  savePcd(blob, path, cloud.sensor_origin_, cloud.sensor_orientation_);
}

}  // namespace binpick
