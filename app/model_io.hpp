#pragma once
/// \file model_io.hpp
/// Loading a part model from a file: a mesh is sampled evenly, a cloud is used as it is.

#include "cloud/cloud_io.hpp"
#include "stages/localize.hpp"

#include <string>
#include <vector>

namespace binpick {

/// True for STL/OBJ, and for PLY files whose header declares faces.
bool isMeshFile(const std::string& path);

/// Loads and prepares a model (see prepareModel; a mesh also gets the polish's sample,
/// samplePolishPoints). Throws std::runtime_error naming the file.
Model loadModel(const std::string& path, Units units, const LocalizeConfig& config,
                std::vector<std::string>* warnings = nullptr);

}  // namespace binpick
