#pragma once
/// \file model_cache.hpp
/// The model preparation cache: a prepared mesh model (matcher.method ppf) kept on disk as one
/// binary file, so that a restart of the cell or a second `binpick locate` reads it instead of
/// sampling the mesh and filling the PPF table again.
///
/// The file: a header (magic, format version, the SHA-256 of the mesh file's bytes, the SHA-256
/// of the settings that shape the prepared model, the payload's size and its SHA-256), then the
/// payload: the surface, verification and polish samples, the convex edges, the whole PPF
/// table, centroid, diameter, symmetry and the mesh. What is cheap to build again (the kd-tree,
/// the PointIndex) is built on reading. A file that does not match in every field is ignored:
/// the model is prepared and the file written again.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "app/app_config.hpp"
#include "app/model_io.hpp"

namespace binpick {

/// SHA-256 (FIPS 180-4, OpenSSL) of `bytes`.
std::array<std::uint8_t, 32> sha256(const std::string& bytes);

/// The text that keys the cache besides the mesh: every key of the localize.model, .ppf,
/// .verify, .icp and .normals sections and matcher.method, with its full-precision value (the
/// config visitor of core/describe.hpp, so a new key is covered without listing it), the model
/// file's unit, the cache format, and the running program (path, size and time of its file: a
/// rebuilt binary does not read what older code prepared).
std::string modelSettingsText(const LocalizeConfig& config, Units units);

/// Whether a model file with this config is cached: a mesh, matched with point pair features.
bool modelCacheable(const std::string& model_path, const LocalizeConfig& config);

/// The cache file of `model_path`: `<dir>/<mesh stem>.model-cache` with dir part.cache, or the
/// folder of `profile` (the part profile in use) when part.cache is empty; "" (no cache) with
/// part.cache_enabled false, or with neither a folder nor a profile.
std::string modelCachePath(const PartConfig& part, const std::string& profile,
                           const std::string& model_path);

/// Writes `model` to `file` (core/file_write.hpp writeFileWhole) under the two keys. Throws
/// std::runtime_error naming the file.
void writeModelCache(const std::string& file, const Model& model,
                     const std::array<std::uint8_t, 32>& mesh_sha,
                     const std::array<std::uint8_t, 32>& settings_sha);

/// The model in `file` when it holds one under these keys; else nullopt and, in `why`, the
/// reason (missing, truncated, bad magic, other version, other mesh or settings, corrupt).
/// `config` gives the ICP distance the rebuilt PointIndex uses; `name` the model's name.
/// Never throws for a bad file.
std::optional<Model> readModelCache(const std::string& file,
                                    const std::array<std::uint8_t, 32>& mesh_sha,
                                    const std::array<std::uint8_t, 32>& settings_sha,
                                    const LocalizeConfig& config, const std::string& name,
                                    std::string* why = nullptr);

/// loadModel with the cache `cache_file` ("" or a model that is not cacheable: loadModel as it
/// is). A cache that does not match is ignored with a warning naming it, and the model is
/// prepared and written there; a folder that cannot be written is a warning, and the model is
/// used without a cache.
Model loadModelCached(const std::string& path, Units units, const LocalizeConfig& config,
                      const std::string& cache_file, std::vector<std::string>* warnings = nullptr);

}  // namespace binpick
