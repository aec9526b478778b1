#pragma once
/// \file file_write.hpp
/// Writing a file so that it is either whole or not there: the text goes to a temporary file
/// beside it, is flushed and checked, and only then renamed over the target (rename(2) is atomic
/// within a file system). A full disk, a missing folder or a read-only target is an error that
/// names the file, and leaves any earlier version as it was.

#include <filesystem>
#include <string>

namespace binpick {

/// Writes `text` to `path` as above. Throws std::runtime_error naming `path`.
void writeFileWhole(const std::filesystem::path& path, const std::string& text);

}  // namespace binpick
