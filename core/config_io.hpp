#pragma once
/// \file config_io.hpp
/// One description per config struct drives loading, dumping and documentation.
///
/// A config struct `C` is described by a free function found by ADL:
///   template <class V> void describe(V& v, C& c) {
///     BINPICK_KEY(v, c, mean_k, "", "neighbours for the mean distance (thesis: 15)");
///     BINPICK_SECTION(v, c, crop_box, "the region of interest");
///   }
/// The key is the member's name and its unit and meaning are written there once: the struct's
/// members carry no comments of their own, and docs/configuration.md is generated from these
/// lines. Loading (YamlLoader) reads every described key, rejects unknown keys by name, and checks
/// types; dumping (YamlWriter) writes every key with its default and a comment; the reference
/// generator lists key, type, default, unit and meaning.

#include <yaml-cpp/yaml.h>

#include "core/describe.hpp"

#include <Eigen/Core>

#include <set>
#include <sstream>
#include <stdexcept>
#include <string>

namespace binpick {

/// A configuration error: names the key (dotted path) and, when known, the file and line.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

namespace config_detail {
template <class T>
const char* typeName();
template <> inline const char* typeName<double>() { return "float"; }
template <> inline const char* typeName<int>() { return "int"; }
template <> inline const char* typeName<bool>() { return "bool"; }
template <> inline const char* typeName<std::string>() { return "string"; }
template <> inline const char* typeName<Eigen::Vector3d>() { return "[x, y, z]"; }

inline std::string where(const YAML::Node& n) {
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
}  // namespace config_detail

/// Reads a YAML map into a described struct; unknown keys are errors naming them.
class YamlLoader {
 public:
  YamlLoader(const YAML::Node& node, std::string prefix) : node_(node), prefix_(std::move(prefix)) {
    if (node_ && !node_.IsNull() && !node_.IsMap())
      throw ConfigError("config section '" + prefix_ + "'" + config_detail::where(node_) +
                        ": expected a map");
  }

  template <class T>
  void operator()(const char* key, T& value, const char* /*unit*/, const char* /*help*/) {
    seen_.insert(key);
    if (!node_ || node_.IsNull()) return;
    const YAML::Node n = node_[key];
    if (n) config_detail::decode(n, value, path(key));
  }

  template <class S>
  void section(const char* key, S& sub, const char* /*help*/) {
    seen_.insert(key);
    YAML::Node n = (node_ && node_.IsMap()) ? node_[key] : YAML::Node();
    YamlLoader inner(n, path(key));
    describe(inner, sub);
    inner.finish();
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
  YAML::Node node_;
  std::string prefix_;
  std::set<std::string> seen_;
};

/// Writes a described struct as commented YAML (every key, its value, unit and meaning).
class YamlWriter {
 public:
  explicit YamlWriter(std::ostream& os, int indent = 0) : os_(os), indent_(indent) {}

  template <class T>
  void operator()(const char* key, T& value, const char* unit, const char* help) {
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

 private:
  void pad() { os_ << std::string(static_cast<std::size_t>(indent_), ' '); }
  std::ostream& os_;
  int indent_;
};

/// Writes a Markdown table row per key: key | type | default | unit | meaning.
class MarkdownWriter {
 public:
  explicit MarkdownWriter(std::ostream& os, std::string prefix = "")
      : os_(os), prefix_(std::move(prefix)) {}

  template <class T>
  void operator()(const char* key, T& value, const char* unit, const char* help) {
    os_ << "| `" << path(key) << "` | " << config_detail::typeName<T>() << " | `"
        << config_detail::encode(value) << "` | " << unit << " | " << help << " |\n";
  }

  template <class S>
  void section(const char* key, S& sub, const char* help) {
    os_ << "| **`" << path(key) << "`** | section | | | " << help << " |\n";
    MarkdownWriter inner(os_, path(key));
    describe(inner, sub);
  }

 private:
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

/// Sets the described keys of `c` that `root` gives (the others keep their values); an unknown
/// key or a bad value is a ConfigError prefixed with `file`.
template <class C>
void applyConfig(const YAML::Node& root, C& c, const std::string& file) {
  try {
    YamlLoader loader(root, "");
    describe(loader, c);
    loader.finish();
  } catch (const ConfigError& e) {
    throw ConfigError(file + ": " + e.what());
  }
}

/// Loads a described struct from a YAML file (missing keys keep their defaults).
template <class C>
C loadConfigFile(const std::string& file) {
  C c;
  applyConfig(loadYamlFile(file), c, file);
  return c;
}

/// Same from a YAML string (tests, embedded defaults).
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
  describe(loader, c);
  loader.finish();
  return c;
}

}  // namespace binpick
