#pragma once
/// \file file_write.hpp
/// The one checked writer every file binpick writes goes through. A regular file is written
/// whole or not at all: the bytes go to a temporary file beside it, are flushed, fsync'ed and
/// checked, and only then renamed over the target (rename(2) is atomic within a file system), so
/// a full disk, a missing folder or a read-only target leaves any earlier version as it was. A
/// target that exists and is not a regular file (a pipe, /dev/stdout, /dev/full) is written in
/// place, every step checked, and never replaced. Encoders that write to files themselves
/// (OpenCV's imwrite, PCL's savePCDFile) are used through their in-memory forms and this.

#include <filesystem>
#include <string>

namespace binpick {

/// Writes `bytes` (text or binary) to `path` as above. Throws std::runtime_error
/// "cannot write 'PATH': ..." with the reason (errno's text where there is one).
void writeFileWhole(const std::filesystem::path& path, const std::string& bytes);

}  // namespace binpick
