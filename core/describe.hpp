#pragma once
/// \file describe.hpp
/// How a config struct names its keys: `describe(v, c)` (core/config_io.hpp) lists each member
/// once with these macros, and every visitor (loading, dumping, the reference) reads that list.
/// Each key carries the values it may take (a range, below) as a mandatory part of its
/// description: the loader refuses a value outside it, naming the key, and the reference lists it.
/// Rules that tie keys together (min below max) go in an optional `check(const C&)` beside
/// `describe`, found by ADL, that throws KeyError; the loader calls it after the struct's keys.

#include <array>
#include <cmath>
#include <cstddef>
#include <iomanip>
#include <sstream>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>

namespace binpick {

/// A number (int, float, or each component of an [x, y, z]): finite and within [lo, hi].
/// Chosen from what the key means (a part's size, a camera's pixels, a controller's limits), so
/// that a typo or a lie is refused.
struct Range {
  double lo, hi;
};

/// Every value of the type: a bool, or a number or text that no bound fits (say why at the key).
/// A number must still be finite.
struct Any {};

/// One of a few strings (an enumeration), as written.
class OneOf {
 public:
  static constexpr std::size_t kMax = 24;
  template <class... S>
  constexpr OneOf(S... names) : names_{names...}, size_(sizeof...(S)) {
    static_assert(sizeof...(S) >= 1 && sizeof...(S) <= kMax, "OneOf takes 1 to 24 names");
  }
  const char* const* begin() const { return names_.data(); }
  const char* const* end() const { return names_.data() + size_; }
  bool contains(const std::string& v) const {
    for (const char* n : *this)
      if (v == n) return true;
    return false;
  }

 private:
  std::array<const char*, kMax> names_;
  std::size_t size_;
};

/// A file or directory name, resolved relative to the config file that gives it. It must exist
/// and be of the given kind; an empty one is allowed only when Optional. Checked once the config
/// is loaded (core/config_io.hpp checkPaths), so every command that loads it agrees.
struct Path {
  enum Kind { File, Dir, FileOrDir };
  enum Need { Required, Optional };
  Kind kind;
  Need need = Required;
};

/// An IPv4 or IPv6 address (inet_pton) or a host name (RFC 1123 labels; not all digits, so that a
/// mistyped IPv4 address such as 999.1.1.1 is not taken for a name).
struct Address {};

/// Whether range R may describe a member of type T: numbers take Range, strings OneOf, Path or
/// Address, and any type Any.
template <class T, class R>
inline constexpr bool kRangeFits = [] {
  constexpr bool text = std::is_same_v<T, std::string>;
  constexpr bool number = !text && !std::is_same_v<T, bool>;  // int, double, [x, y, z]
  if constexpr (std::is_same_v<R, Any>) return true;
  if constexpr (std::is_same_v<R, Range>) return number;
  return text &&
         (std::is_same_v<R, OneOf> || std::is_same_v<R, Path> || std::is_same_v<R, Address>);
}();

/// What a struct's `check(const C&)` throws for a rule between its keys: the key that breaks it
/// (relative to the struct; dotted for a member of a nested one) and the rule. The loader turns it
/// into a ConfigError with the key's full name and line.
class KeyError : public std::invalid_argument {
 public:
  KeyError(std::string key, const std::string& what)
      : std::invalid_argument(what), key_(std::move(key)) {}
  const std::string& key() const { return key_; }

 private:
  std::string key_;
};

/// A number as the reference and the errors show it: nan, inf, or up to 10 significant digits.
inline std::string configNumber(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  std::ostringstream os;
  os << std::setprecision(10) << v;
  return os.str();
}

/// For check(): the box from corner `lo` to corner `hi` (each an [x, y, z]) is not empty, i.e.
/// lo is below hi on every axis; else a KeyError naming `lo_key`.
template <class V3>
void checkBelow(const V3& lo, const V3& hi, const char* lo_key, const char* hi_key) {
  for (int i = 0; i < 3; ++i)
    if (!(lo[i] < hi[i]))
      throw KeyError(lo_key, std::string("must be below ") + hi_key + " on every axis, got " +
                                 "xyz"[i] + " = " + configNumber(lo[i]) +
                                 " >= " + configNumber(hi[i]));
}

/// For check(): a <= b, else a KeyError naming `a_key`.
inline void checkNotAbove(double a, double b, const char* a_key, const char* b_key) {
  if (!(a <= b))
    throw KeyError(a_key, std::string("must not exceed ") + b_key + " (" + configNumber(b) +
                              "), got " + configNumber(a));
}

}  // namespace binpick

/// Describes member `m` of config struct `c` to visitor `v` under the key "m": its unit ("" if
/// none), then the values it may take (Range{lo, hi}, OneOf{...}, Path{...}, Address{}, Any{}),
/// then its meaning. Written BINPICK_KEY(v, c, m, unit, range, help); variadic only because a
/// braced range holds commas. A description without a range does not compile.
#define BINPICK_KEY(v, c, m, unit, ...) (v)(#m, (c).m, unit, __VA_ARGS__)
/// Describes the nested config struct `c.m` as the section "m".
#define BINPICK_SECTION(v, c, m, help) (v).section(#m, (c).m, help)
/// Describes the std::vector `c.m` of described structs as the list "m": in YAML a sequence of
/// maps, each element's keys with the element struct's defaults and ranges; named `m[i].key` in
/// errors. A list given in a later config layer replaces the earlier one.
#define BINPICK_LIST(v, c, m, help) (v).list(#m, (c).m, help)
