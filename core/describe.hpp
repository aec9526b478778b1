#pragma once
/// \file describe.hpp
/// How a config struct names its keys: `describe(v, c)` (core/config_io.hpp) lists each member
/// once with these macros, and every visitor (loading, dumping, the reference) reads that list.

/// Describes member `m` of config struct `c` to visitor `v` under the key "m", with its unit ("" if
/// none) and meaning.
#define BINPICK_KEY(v, c, m, unit, help) v(#m, (c).m, unit, help)
/// Describes the nested config struct `c.m` as the section "m".
#define BINPICK_SECTION(v, c, m, help) (v).section(#m, (c).m, help)
