#include "cloud/ply_read.hpp"

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace binpick {

namespace {

enum class Format { Ascii, Little, Big };

enum class Type { I8, U8, I16, U16, I32, U32, F32, F64 };

struct Property {
  std::string name;
  Type type = Type::F32;
  bool list = false;
  Type count_type = Type::U8;
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<Property> properties;
};

int typeSize(Type t) {
  switch (t) {
    case Type::I8:
    case Type::U8:
      return 1;
    case Type::I16:
    case Type::U16:
      return 2;
    case Type::I32:
    case Type::U32:
    case Type::F32:
      return 4;
    case Type::F64:
      return 8;
  }
  return 0;
}

bool parseType(const std::string& s, Type* t) {
  static constexpr std::pair<const char*, Type> kNames[] = {
      {"char", Type::I8},   {"int8", Type::I8},     {"uchar", Type::U8},   {"uint8", Type::U8},
      {"short", Type::I16}, {"int16", Type::I16},   {"ushort", Type::U16}, {"uint16", Type::U16},
      {"int", Type::I32},   {"int32", Type::I32},   {"uint", Type::U32},   {"uint32", Type::U32},
      {"float", Type::F32}, {"float32", Type::F32}, {"double", Type::F64}, {"float64", Type::F64}};
  for (const auto& [n, type] : kNames)
    if (s == n) {
      *t = type;
      return true;
    }
  return false;
}

/// Reads values one after the other from the data after the header.
class Data {
 public:
  Data(const std::string& bytes, std::size_t at, Format format, std::string name)
      : b_(bytes), at_(at), format_(format), name_(std::move(name)) {}

  /// One value of type `t`; false at the end of the data (or, ascii, a token that is no number).
  bool read(Type t, double* v) {
    if (format_ == Format::Ascii) {
      while (at_ < b_.size() && std::isspace(static_cast<unsigned char>(b_[at_]))) ++at_;
      if (at_ >= b_.size()) return false;
      const char* start = b_.c_str() + at_;
      char* end = nullptr;
      *v = std::strtod(start, &end);
      if (end == start) return false;
      at_ += static_cast<std::size_t>(end - start);
      return true;
    }
    const int n = typeSize(t);
    if (at_ + n > b_.size()) return false;
    unsigned char raw[8];
    std::memcpy(raw, b_.data() + at_, n);
    at_ += n;
    const bool swap = (format_ == Format::Big) != (bigEndianHost());
    if (swap)
      for (int i = 0; i < n / 2; ++i) std::swap(raw[i], raw[n - 1 - i]);
    switch (t) {
      case Type::I8:
        *v = static_cast<std::int8_t>(raw[0]);
        break;
      case Type::U8:
        *v = raw[0];
        break;
      case Type::I16:
        *v = get<std::int16_t>(raw);
        break;
      case Type::U16:
        *v = get<std::uint16_t>(raw);
        break;
      case Type::I32:
        *v = get<std::int32_t>(raw);
        break;
      case Type::U32:
        *v = get<std::uint32_t>(raw);
        break;
      case Type::F32:
        *v = get<float>(raw);
        break;
      case Type::F64:
        *v = get<double>(raw);
        break;
    }
    return true;
  }

 private:
  static bool bigEndianHost() {
    const std::uint16_t one = 1;
    unsigned char first;
    std::memcpy(&first, &one, 1);
    return first == 0;
  }
  template <class T>
  static double get(const unsigned char* raw) {
    T v;
    std::memcpy(&v, raw, sizeof v);
    return static_cast<double>(v);
  }

  const std::string& b_;
  std::size_t at_;
  Format format_;
  std::string name_;
};

}  // namespace

namespace {

PlyContents read(const std::filesystem::path& path, double scale, bool faces) {
  const std::string name = path.string();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(name + ": cannot open");
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto fail = [&](const std::string& what) { throw std::runtime_error(name + ": " + what); };

  // Header: lines up to end_header.
  Format format = Format::Ascii;
  bool have_format = false;
  std::vector<Element> elements;
  std::size_t at = 0;
  bool ended = false;
  for (int line_no = 0; at < bytes.size() && at < 65536; ++line_no) {
    std::size_t eol = bytes.find('\n', at);
    if (eol == std::string::npos) eol = bytes.size();
    std::string line = bytes.substr(at, eol - at);
    at = eol + 1;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ls(line);
    std::vector<std::string> t;
    for (std::string w; ls >> w;) t.push_back(w);
    if (line_no == 0) {
      if (t.size() != 1 || t[0] != "ply") fail("not a PLY file (no 'ply' on its first line)");
      continue;
    }
    if (t.empty() || t[0] == "comment" || t[0] == "obj_info") continue;
    if (t[0] == "end_header") {
      ended = true;
      break;
    }
    if (t[0] == "format") {
      if (t.size() < 2) fail("bad PLY format line '" + line + "'");
      if (t[1] == "ascii")
        format = Format::Ascii;
      else if (t[1] == "binary_little_endian")
        format = Format::Little;
      else if (t[1] == "binary_big_endian")
        format = Format::Big;
      else
        fail("unknown PLY format '" + t[1] + "'");
      have_format = true;
    } else if (t[0] == "element") {
      if (t.size() != 3 || t[2].find_first_not_of("0123456789") != std::string::npos ||
          t[2].size() > 12)
        fail("bad PLY element line '" + line + "'");
      elements.push_back({t[1], std::stoull(t[2]), {}});
    } else if (t[0] == "property") {
      if (elements.empty()) fail("PLY property before any element: '" + line + "'");
      Property p;
      bool ok = false;
      if (t.size() == 5 && t[1] == "list") {
        ok = parseType(t[2], &p.count_type) && parseType(t[3], &p.type);
        p.list = true;
        p.name = t[4];
      } else if (t.size() == 3) {
        ok = parseType(t[1], &p.type);
        p.name = t[2];
      }
      if (!ok) fail("bad PLY property line '" + line + "'");
      elements.back().properties.push_back(p);
    } else {
      fail("unknown PLY header line '" + line + "'");
    }
  }
  if (!ended) fail("not a readable PLY file (no end_header)");
  if (!have_format) fail("PLY header has no format line");

  const Element* vertex = nullptr;
  for (const auto& e : elements)
    if (e.name == "vertex") vertex = &e;
  if (!vertex) fail("PLY has no vertex element");
  int ix = -1, iy = -1, iz = -1;
  for (std::size_t i = 0; i < vertex->properties.size(); ++i) {
    const auto& p = vertex->properties[i];
    if (p.list) continue;
    if (p.name == "x") ix = static_cast<int>(i);
    if (p.name == "y") iy = static_cast<int>(i);
    if (p.name == "z") iz = static_cast<int>(i);
  }
  if (ix < 0 || iy < 0 || iz < 0) fail("PLY vertex element has no x y z properties");

  auto cloud = std::make_shared<Cloud>();
  PlyContents out;
  long viewport[2] = {0, 0};
  Data data(bytes, at, format, name);
  for (const auto& e : elements) {
    const bool is_vertex = &e == vertex, is_camera = e.name == "camera";
    const bool is_face = faces && e.name == "face";
    // After the points only PCL's camera element (the grid) and, for a mesh, the faces are
    // needed: stop at anything else.
    if (&e > vertex && !is_camera && !is_face && e.count > 0) break;
    if (is_face) out.faces.reserve(e.count);
    if (is_vertex) cloud->reserve(e.count);
    std::vector<double> row(e.properties.size());
    for (std::uint64_t k = 0; k < e.count; ++k) {
      for (std::size_t i = 0; i < e.properties.size(); ++i) {
        const auto& p = e.properties[i];
        double v = 0;
        const auto truncated = [&] {
          fail("truncated PLY (a half-written file?): its data end in " + e.name + " " +
               std::to_string(k) + " of the " + std::to_string(e.count) + " the header gives");
        };
        if (!p.list) {
          if (!data.read(p.type, &v)) truncated();
          row[i] = v;
          continue;
        }
        double n = 0;
        if (!data.read(p.count_type, &n)) truncated();
        if (!(n >= 0 && n <= 1e6))
          fail("bad PLY list length in " + e.name + " " + std::to_string(k));
        const bool indices = is_face && (p.name == "vertex_indices" || p.name == "vertex_index");
        if (indices) out.faces.emplace_back();
        for (long j = 0; j < static_cast<long>(n); ++j) {
          if (!data.read(p.type, &v)) truncated();
          if (indices) out.faces.back().push_back(static_cast<std::int64_t>(v));
        }
      }
      if (is_vertex) {
        cloud->push_back(Point(static_cast<float>(row[ix] * scale),
                               static_cast<float>(row[iy] * scale),
                               static_cast<float>(row[iz] * scale)));
      } else if (is_camera && k == 0) {
        for (std::size_t i = 0; i < e.properties.size(); ++i) {
          if (e.properties[i].name == "viewportx") viewport[0] = std::lround(row[i]);
          if (e.properties[i].name == "viewporty") viewport[1] = std::lround(row[i]);
        }
      }
    }
  }
  const std::size_t n = cloud->size();
  if (viewport[0] > 1 && viewport[1] > 1 &&
      static_cast<std::size_t>(viewport[0]) * static_cast<std::size_t>(viewport[1]) == n) {
    cloud->width = static_cast<std::uint32_t>(viewport[0]);
    cloud->height = static_cast<std::uint32_t>(viewport[1]);
  } else {
    cloud->width = static_cast<std::uint32_t>(n);
    cloud->height = 1;
  }
  cloud->is_dense = false;
  out.vertices = cloud;
  return out;
}

}  // namespace

CloudPtr readPlyVertices(const std::filesystem::path& path, double scale) {
  return read(path, scale, false).vertices;
}

PlyContents readPly(const std::filesystem::path& path, double scale) {
  return read(path, scale, true);
}

}  // namespace binpick
