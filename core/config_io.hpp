#pragma once
/// \file config_io.hpp
/// One description per config struct drives loading, checking, dumping and documentation.
///
/// A config struct `C` is described by a free function found by ADL:
///   template <class V> void describe(V& v, C& c) {
///     BINPICK_KEY(v, c, mean_k, "", Range{2, 200}, "neighbours for each point's mean distance");
///     BINPICK_SECTION(v, c, crop_box, "the region of interest");
///   }
/// and, where keys depend on each other, by `void check(const C& c)` beside it (throws KeyError
/// naming the key; core/describe.hpp). The key is the member's name and its unit, range and
/// meaning are written there once: the struct's members carry no comments of their own, and
/// docs/configuration.md is generated from these lines.
///
/// Loading (YamlLoader) reads every described key, refuses unknown keys and keys given twice by
/// name, checks types, then each value against its range (finite, within [lo, hi], one of the
/// names, an address) and, after a struct's keys, its check(). Relative paths are resolved
/// against the config file's folder; whether they exist is checked once the config is complete
/// (checkPaths). Errors name the dotted key, the value, what is allowed and the line. Dumping
/// (YamlWriter) writes every key with its default and a comment; the reference (MarkdownWriter)
/// lists key, type, default, unit, range and meaning.

#include <arpa/inet.h>
#include <yaml-cpp/yaml.h>

#include "core/describe.hpp"

#include <Eigen/Core>

#include <cctype>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>
#include <utility>

namespace binpick {

/// A configuration error: names the key (dotted path) and, when known, the file and line.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Where a path key was given: the file and its line (1-based; 0: unknown).
struct PathOrigin {
  std::string file;
  int line = 0;
};
/// The path keys a load gave, by dotted key (the last file that gives one wins).
using PathOrigins = std::map<std::string, PathOrigin>;

namespace config_detail {
template <class T>
const char* typeName();
template <> inline const char* typeName<double>() { return "float"; }
template <> inline const char* typeName<int>() { return "int"; }
template <> inline const char* typeName<bool>() { return "bool"; }
template <> inline const char* typeName<std::string>() { return "string"; }
template <> inline const char* typeName<Eigen::Vector3d>() { return "[x, y, z]"; }

inline std::string where(const YAML::Node& n) {
  if (!n) return "";
  const auto m = n.Mark();
  return m.line >= 0 ? " (line " + std::to_string(m.line + 1) + ")" : "";
}

template <class T>
void decode(const YAML::Node& n, T& out, const std::string& key) {
  try {
    if constexpr (std::is_same_v<T, Eigen::Vector3d>) {
      if (!n.IsSequence() || n.size() != 3) throw YAML::Exception(n.Mark(), "expected [x, y, z]");
      for (int i = 0; i < 3; ++i) out[i] = n[static_cast<std::size_t>(i)].as<double>();
    } else {
      if (!n.IsScalar()) throw YAML::Exception(n.Mark(), "expected a scalar");
      out = n.as<T>();
    }
  } catch (const YAML::Exception&) {
    throw ConfigError("config key '" + key + "'" + where(n) + ": expected " + typeName<T>());
  }
}

inline std::string formatNumber(double v) { return configNumber(v); }

template <class T>
std::string encode(const T& v) {
  std::ostringstream os;
  if constexpr (std::is_same_v<T, Eigen::Vector3d>) {
    os << "[" << v.x() << ", " << v.y() << ", " << v.z() << "]";
  } else if constexpr (std::is_same_v<T, bool>) {
    os << (v ? "true" : "false");
  } else if constexpr (std::is_same_v<T, std::string>) {
    os << '"' << v << '"';
  } else {
    os << v;
  }
  return os.str();
}

inline std::string rangeText(const Range& r) {
  return formatNumber(r.lo) + " to " + formatNumber(r.hi);
}
inline std::string oneOfText(const OneOf& o, const char* quote, const char* separator) {
  std::string s;
  for (const char* n : o) {
    if (!s.empty()) s += separator;
    s += std::string(quote) + (*n ? n : "\"\"") + quote;  // "" for the empty name
  }
  return s;
}
inline std::string pathText(const Path& p) {
  std::string s = p.kind == Path::File  ? "an existing file"
                  : p.kind == Path::Dir ? "an existing directory"
                                        : "an existing file or directory";
  return p.need == Path::Optional ? s + " or empty" : s;
}

/// Whether `s` is an IPv4 or IPv6 address, or a host name: labels of 1 to 63 letters, digits and
/// hyphens (not first or last), 253 characters at most, and not all digits in the last label
/// (RFC 1123 and RFC 3696 sec. 2: else 999.1.1.1 would pass as a name).
inline bool validAddress(const std::string& s) {
  unsigned char buf[16];
  if (inet_pton(AF_INET, s.c_str(), buf) == 1 || inet_pton(AF_INET6, s.c_str(), buf) == 1)
    return true;
  std::string name = s;
  if (!name.empty() && name.back() == '.') name.pop_back();  // a fully qualified name
  if (name.empty() || name.size() > 253) return false;
  std::string label;
  std::istringstream in(name);
  bool last_all_digits = false;
  std::size_t labels = 0, chars = 0;
  while (std::getline(in, label, '.')) {
    ++labels;
    chars += label.size() + 1;
    if (label.empty() || label.size() > 63 || label.front() == '-' || label.back() == '-')
      return false;
    last_all_digits = true;
    for (const char ch : label) {
      const auto u = static_cast<unsigned char>(ch);
      if (!std::isalnum(u) && ch != '-') return false;
      if (!std::isdigit(u)) last_all_digits = false;
    }
  }
  return labels > 0 && chars == name.size() + 1 && !last_all_digits;
}

/// Why `v` is outside `range` ("" when it is inside), for the messages "expected ..., got ...".
/// Paths are checked against the file system by checkPaths, once the config is complete.
template <class T, class R>
std::string violation(const R& range, const T& v, const char* unit) {
  static_assert(kRangeFits<T, R>, "this range does not fit the key's type (core/describe.hpp)");
  const std::string u = unit && *unit ? std::string(" ") + unit : "";
  if constexpr (std::is_same_v<T, Eigen::Vector3d>) {
    static const char* const axis[] = {"x", "y", "z"};
    for (int i = 0; i < 3; ++i) {
      const double x = v[i];
      if constexpr (std::is_same_v<R, Range>) {
        if (!(x >= range.lo && x <= range.hi))
          return "expected " + rangeText(range) + u + " on every axis, got " + axis[i] + " = " +
                 formatNumber(x);
      } else if (!std::isfinite(x)) {
        return std::string("expected a finite number on every axis, got ") + axis[i] + " = " +
               formatNumber(x);
      }
    }
    return "";
  } else if constexpr (std::is_same_v<R, Range>) {
    const double x = static_cast<double>(v);
    if (!(x >= range.lo && x <= range.hi))
      return "expected " + rangeText(range) + u + ", got " + formatNumber(x);
    return "";
  } else if constexpr (std::is_same_v<R, OneOf>) {
    if (!range.contains(v)) return "expected " + oneOfText(range, "", " | ") + ", got '" + v + "'";
    return "";
  } else if constexpr (std::is_same_v<R, Address>) {
    if (!validAddress(v)) return "expected an IPv4 or IPv6 address or a host name, got '" + v + "'";
    return "";
  } else if constexpr (std::is_floating_point_v<T>) {  // Any
    if (!std::isfinite(v)) return "expected a finite number, got " + formatNumber(v);
    return "";
  } else {
    return "";
  }
}

/// Why the file system refuses path `p` for `range` ("" when it exists and is of its kind).
inline std::string pathViolation(const Path& range, const std::string& p) {
  if (p.empty()) {
    if (range.need == Path::Optional) return "";
    return std::string("expected ") + pathText(range) + ", got an empty name";
  }
  std::error_code ec;
  const auto st = std::filesystem::status(p, ec);
  if (!std::filesystem::exists(st)) return "'" + p + "' does not exist";
  const bool dir = std::filesystem::is_directory(st);
  if (range.kind == Path::File && dir) return "'" + p + "' is a directory, expected a file";
  if (range.kind == Path::Dir && !dir) return "'" + p + "' is not a directory";
  return "";
}

/// The node of dotted key `key` under `node` (an invalid node when it is not given there).
inline YAML::Node findKey(const YAML::Node& node, const std::string& key) {
  YAML::Node n = node;
  std::size_t start = 0;
  while (true) {
    if (!n || !n.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
    const std::size_t dot = key.find('.', start);
    const std::string part = key.substr(start, dot == std::string::npos ? dot : dot - start);
    const YAML::Node& map = n;  // const: looking up never adds the key
    const YAML::Node next = map[part];
    if (!next) return YAML::Node(YAML::NodeType::Undefined);
    n.reset(next);
    if (dot == std::string::npos) return n;
    start = dot + 1;
  }
}

/// Whether `check(const C&)` exists for C (found by ADL).
template <class C, class = void>
struct HasCheck : std::false_type {};
template <class C>
struct HasCheck<C, std::void_t<decltype(check(std::declval<const C&>()))>> : std::true_type {};

/// Runs `check(c)` when C has one; a KeyError becomes a ConfigError naming `prefix`.key and, when
/// `node` gives the key, its line.
template <class C>
void checkRules(const C& c, const std::string& prefix, const YAML::Node& node) {
  if constexpr (HasCheck<C>::value) {
    try {
      check(c);
    } catch (const KeyError& e) {
      const std::string key = prefix.empty() ? e.key() : prefix + "." + e.key();
      throw ConfigError("config key '" + key + "'" + where(findKey(node, e.key())) + ": " +
                        e.what());
    }
  }
}
}  // namespace config_detail

/// What a load from a file needs to know beyond the YAML: the file (relative path keys are
/// resolved against its folder) and where to note the path keys it gives.
struct LoadContext {
  std::string file;
  PathOrigins* origins = nullptr;
};

/// Reads a YAML map into a described struct; unknown keys, keys given twice and values outside
/// their range are errors naming them.
class YamlLoader {
 public:
  YamlLoader(const YAML::Node& node, std::string prefix, const LoadContext* context = nullptr)
      : node_(node), prefix_(std::move(prefix)), context_(context) {
    if (node_ && !node_.IsNull() && !node_.IsMap())
      throw ConfigError("config section '" + prefix_ + "'" + config_detail::where(node_) +
                        ": expected a map");
    refuseDuplicates();
  }

  /// Loads `c`: its keys, then the unknown ones (refused), then its check().
  template <class C>
  void load(C& c) {
    describe(*this, c);
    finish();
    config_detail::checkRules(c, prefix_, node_);
  }

  template <class T, class R>
  void operator()(const char* key, T& value, const char* unit, const R& range,
                  const char* /*help*/) {
    seen_.insert(key);
    if (!node_ || node_.IsNull()) return;
    const YAML::Node n = node_[key];
    if (!n) return;
    config_detail::decode(n, value, path(key));
    const std::string why = config_detail::violation(range, value, unit);
    if (!why.empty())
      throw ConfigError("config key '" + path(key) + "'" + config_detail::where(n) + ": " + why);
    if constexpr (std::is_same_v<R, Path>) notePath(key, value, n);
  }

  template <class S>
  void section(const char* key, S& sub, const char* /*help*/) {
    seen_.insert(key);
    YAML::Node n = (node_ && node_.IsMap()) ? node_[key] : YAML::Node();
    YamlLoader inner(n, path(key), context_);
    inner.load(sub);
  }

  template <class S>
  void list(const char* key, std::vector<S>& items, const char* /*help*/) {
    seen_.insert(key);
    if (!node_ || !node_.IsMap()) return;
    const YAML::Node n = node_[key];
    if (!n) return;
    if (!n.IsNull() && !n.IsSequence())
      throw ConfigError("config key '" + path(key) + "'" + config_detail::where(n) +
                        ": expected a list (a sequence of maps)");
    std::vector<S> out;
    if (n.IsSequence())
      for (std::size_t i = 0; i < n.size(); ++i) {
        S item;
        YamlLoader inner(n[i], path(key) + "[" + std::to_string(i) + "]", context_);
        inner.load(item);
        out.push_back(std::move(item));
      }
    items = std::move(out);
  }

  /// Throws ConfigError naming the first key that no field describes.
  void finish() const {
    if (!node_ || !node_.IsMap()) return;
    for (const auto& kv : node_) {
      const auto k = kv.first.as<std::string>();
      if (!seen_.count(k))
        throw ConfigError("unknown config key '" + path(k.c_str()) + "'" +
                          config_detail::where(kv.first));
    }
  }

 private:
  std::string path(const char* key) const { return prefix_.empty() ? key : prefix_ + "." + key; }

  /// yaml-cpp keeps both entries of a key given twice in one map (and reads the first): refused.
  void refuseDuplicates() const {
    if (!node_ || !node_.IsMap()) return;
    std::map<std::string, YAML::Node> first;
    for (const auto& kv : node_) {
      if (!kv.first.IsScalar())
        throw ConfigError("config section '" + prefix_ + "'" + config_detail::where(kv.first) +
                          ": a key must be a plain name");
      const auto k = kv.first.as<std::string>();
      const auto [it, fresh] = first.emplace(k, kv.first);
      if (!fresh) {
        const int line = it->second.Mark().line;
        throw ConfigError("config key '" + path(k.c_str()) + "'" + config_detail::where(kv.first) +
                          ": given twice in one map" +
                          (line >= 0 ? " (first at line " + std::to_string(line + 1) + ")" : ""));
      }
    }
  }

  /// A relative path is resolved against the config file's folder, and noted for checkPaths.
  void notePath(const char* key, std::string& value, const YAML::Node& n) const {
    if (!context_) return;
    if (!value.empty() && !context_->file.empty() && std::filesystem::path(value).is_relative())
      value =
          (std::filesystem::path(context_->file).parent_path() / value).lexically_normal().string();
    if (context_->origins) (*context_->origins)[path(key)] = {context_->file, n.Mark().line + 1};
  }

  YAML::Node node_;
  std::string prefix_;
  const LoadContext* context_;
  std::set<std::string> seen_;
};

/// Checks every key of a described struct against its range and every struct's check(): for a
/// config built or changed in code (a loaded one has been checked while loading). Paths are not
/// looked up (checkPaths).
class RangeChecker {
 public:
  explicit RangeChecker(std::string prefix = "") : prefix_(std::move(prefix)) {}

  template <class C>
  void run(const C& c) {
    describe(*this, const_cast<C&>(c));  // the visitor only reads
    config_detail::checkRules(c, prefix_, YAML::Node());
  }

  template <class T, class R>
  void operator()(const char* key, T& value, const char* unit, const R& range, const char*) {
    const std::string why = config_detail::violation(range, value, unit);
    if (!why.empty()) throw ConfigError("config key '" + path(key) + "': " + why);
  }

  template <class S>
  void section(const char* key, S& sub, const char*) {
    RangeChecker inner(path(key));
    inner.run(sub);
  }

  template <class S>
  void list(const char* key, std::vector<S>& items, const char*) {
    for (std::size_t i = 0; i < items.size(); ++i) {
      RangeChecker inner(path(key) + "[" + std::to_string(i) + "]");
      inner.run(items[i]);
    }
  }

 private:
  std::string path(const char* key) const { return prefix_.empty() ? key : prefix_ + "." + key; }
  std::string prefix_;
};

/// Throws ConfigError naming the first key outside its range or breaking its struct's check();
/// the keys are named `prefix`.key when a prefix is given.
template <class C>
void checkConfig(const C& c, const std::string& prefix = "") {
  RangeChecker checker(prefix);
  checker.run(c);
}

/// Checks that every path key names what exists, of its kind (Path in core/describe.hpp). The
/// error names the file and line that gave the key (from `origins`), else `file`.
class PathChecker {
 public:
  PathChecker(std::string prefix, const PathOrigins& origins, std::string file)
      : prefix_(std::move(prefix)), origins_(origins), file_(std::move(file)) {}

  template <class T, class R>
  void operator()(const char* key, T& value, const char*, const R& range, const char*) {
    if constexpr (std::is_same_v<R, Path>) {
      const std::string why = config_detail::pathViolation(range, value);
      if (why.empty()) return;
      const auto it = origins_.find(path(key));
      std::string head = it != origins_.end() ? it->second.file : file_;
      head = head.empty() ? "" : head + ": ";
      const std::string line = it != origins_.end() && it->second.line > 0
                                   ? " (line " + std::to_string(it->second.line) + ")"
                                   : "";
      throw ConfigError(head + "config key '" + path(key) + "'" + line + ": " + why);
    }
  }

  template <class S>
  void section(const char* key, S& sub, const char*) {
    PathChecker inner(path(key), origins_, file_);
    describe(inner, sub);
  }

  template <class S>
  void list(const char* key, std::vector<S>& items, const char*) {
    for (std::size_t i = 0; i < items.size(); ++i) {
      PathChecker inner(path(key) + "[" + std::to_string(i) + "]", origins_, file_);
      describe(inner, items[i]);
    }
  }

 private:
  std::string path(const char* key) const { return prefix_.empty() ? key : prefix_ + "." + key; }
  std::string prefix_;
  const PathOrigins& origins_;
  std::string file_;
};

/// Throws ConfigError for the first path key of `c` that names nothing, or the wrong kind.
template <class C>
void checkPaths(const C& c, const PathOrigins& origins = {}, const std::string& file = "") {
  PathChecker checker("", origins, file);
  describe(checker, const_cast<C&>(c));  // the visitor only reads
}

/// Writes a described struct as commented YAML (every key, its value, unit and meaning).
class YamlWriter {
 public:
  explicit YamlWriter(std::ostream& os, int indent = 0) : os_(os), indent_(indent) {}

  template <class T, class R>
  void operator()(const char* key, T& value, const char* unit, const R& /*range*/,
                  const char* help) {
    pad();
    os_ << key << ": " << config_detail::encode(value) << "  # " << help;
    if (unit && *unit) os_ << " [" << unit << "]";
    os_ << "\n";
  }

  template <class S>
  void section(const char* key, S& sub, const char* help) {
    pad();
    os_ << "# " << help << "\n";
    pad();
    os_ << key << ":\n";
    YamlWriter inner(os_, indent_ + 2);
    describe(inner, sub);
  }

  /// Each element as a map under a `-` (an empty list as `[]`).
  template <class S>
  void list(const char* key, std::vector<S>& items, const char* help) {
    pad();
    os_ << "# " << help << "\n";
    pad();
    os_ << key << ":" << (items.empty() ? " []" : "") << "\n";
    for (S& item : items) {
      pad();
      os_ << "  -\n";
      YamlWriter inner(os_, indent_ + 4);
      describe(inner, item);
    }
  }

 private:
  void pad() { os_ << std::string(static_cast<std::size_t>(indent_), ' '); }
  std::ostream& os_;
  int indent_;
};

/// Writes a Markdown table row per key: key | type | default | unit | range | meaning.
class MarkdownWriter {
 public:
  explicit MarkdownWriter(std::ostream& os, std::string prefix = "")
      : os_(os), prefix_(std::move(prefix)) {}

  /// The table's head, for the rows below it.
  static const char* header() {
    return "| key | type | default | unit | range | meaning |\n|---|---|---|---|---|---|\n";
  }

  template <class T, class R>
  void operator()(const char* key, T& value, const char* unit, const R& range, const char* help) {
    static_assert(kRangeFits<T, R>, "this range does not fit the key's type (core/describe.hpp)");
    os_ << "| `" << path(key) << "` | " << config_detail::typeName<T>() << " | `"
        << config_detail::encode(value) << "` | " << unit << " | " << text<T>(range) << " | "
        << cell(help) << " |\n";
  }

  template <class S>
  void section(const char* key, S& sub, const char* help) {
    os_ << "| **`" << path(key) << "`** | section | | | | " << cell(help) << " |\n";
    MarkdownWriter inner(os_, path(key));
    describe(inner, sub);
  }

  /// The list's row, then an element's keys (with the element's defaults) as `key[].name`.
  template <class S>
  void list(const char* key, std::vector<S>& items, const char* help) {
    os_ << "| **`" << path(key) << "`** | list | `" << (items.empty() ? "[]" : "...")
        << "` | | | " << cell(help) << " |\n";
    S element;
    MarkdownWriter inner(os_, path(key) + "[]");
    describe(inner, element);
  }

 private:
  /// A table cell: a '|' of the text would end it.
  static std::string cell(const char* text) {
    std::string s;
    for (const char* p = text; *p; ++p) s += *p == '|' ? std::string("\\|") : std::string(1, *p);
    return s;
  }
  template <class T>
  static std::string text(const Range& r) {
    const std::string s = config_detail::rangeText(r);
    return std::is_same_v<T, Eigen::Vector3d> ? s + " each" : s;
  }
  template <class T>
  static std::string text(const Any&) {
    return std::is_same_v<T, bool> ? "true, false" : "any";
  }
  template <class T>
  static std::string text(const OneOf& o) {
    return config_detail::oneOfText(o, "`", ", ");
  }
  template <class T>
  static std::string text(const Path& p) {
    return config_detail::pathText(p);
  }
  template <class T>
  static std::string text(const Address&) {
    return "IPv4, IPv6 or host name";
  }
  std::string path(const char* key) const { return prefix_.empty() ? key : prefix_ + "." + key; }
  std::ostream& os_;
  std::string prefix_;
};

/// Parses a YAML file; a file that cannot be read or parsed is a ConfigError naming it.
inline YAML::Node loadYamlFile(const std::string& file) {
  try {
    return YAML::LoadFile(file);
  } catch (const YAML::BadFile&) {
    throw ConfigError("cannot read config file '" + file + "'");
  } catch (const YAML::Exception& e) {
    throw ConfigError("config file '" + file + "': " + e.what());
  }
}

/// Sets the described keys of `c` that `root` gives (the others keep their values) and checks
/// them; relative path keys are resolved against `file`'s folder and, with `origins`, noted
/// there. An unknown key, a key given twice or a bad value is a ConfigError prefixed with `file`.
/// The paths are not looked up here (checkPaths, once every layer is loaded).
template <class C>
void applyConfig(const YAML::Node& root, C& c, const std::string& file,
                 PathOrigins* origins = nullptr) {
  const LoadContext context{file, origins};
  try {
    YamlLoader loader(root, "", &context);
    loader.load(c);
  } catch (const ConfigError& e) {
    throw ConfigError(file + ": " + e.what());
  }
}

/// Loads a described struct from a YAML file (missing keys keep their defaults), its path keys
/// relative to the file and checked to exist.
template <class C>
C loadConfigFile(const std::string& file) {
  C c;
  PathOrigins origins;
  applyConfig(loadYamlFile(file), c, file, &origins);
  checkPaths(c, origins, file);
  return c;
}

/// Same from a YAML string (tests, embedded defaults); path keys are taken as written and not
/// looked up.
template <class C>
C loadConfigString(const std::string& text) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(std::string("config: ") + e.what());
  }
  C c;
  YamlLoader loader(root, "");
  loader.load(c);
  return c;
}

}  // namespace binpick
