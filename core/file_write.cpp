#include "core/file_write.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <system_error>

#include <sys/stat.h>
#include <unistd.h>

namespace binpick {
namespace {

[[noreturn]] void fail(const std::filesystem::path& path, const std::string& what, int err) {
  throw std::runtime_error("cannot write '" + path.string() + "': " + what +
                           (err ? std::string(": ") + std::strerror(err) : ""));
}

/// Writes, flushes and closes `f`; the first errno of the three, 0 when all went well.
/// fsync only where `sync`: pipes and character devices do not support it (EINVAL).
int writeAndClose(std::FILE* f, const std::string& bytes, bool sync) {
  errno = 0;
  const bool written = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  int err = written ? 0 : (errno ? errno : EIO);
  if (std::fflush(f) != 0 && !err) err = errno ? errno : EIO;
  if (sync && ::fsync(::fileno(f)) != 0 && !err) err = errno;
  if (std::fclose(f) != 0 && !err) err = errno ? errno : EIO;
  return err;
}

}  // namespace

void writeFileWhole(const std::filesystem::path& path, const std::string& bytes) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);  // follows a symbolic link
  if (fs::exists(st) && fs::is_directory(st)) fail(path, "it is a directory", 0);
  if (fs::exists(st) && !fs::is_regular_file(st)) {
    std::FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) fail(path, "cannot open", errno);
    if (const int err = writeAndClose(f, bytes, false)) fail(path, "the write failed", err);
    return;
  }
  // A link to a regular file is written through: the file it names is replaced, the link kept.
  // (a link that names no file yet is followed as well: the file is created where it points)
  fs::path target = path;
  for (int hops = 0; fs::is_symlink(fs::symlink_status(target, ec)); ++hops) {
    if (hops == 40) fail(path, "cannot resolve the link", ELOOP);
    const fs::path to = fs::read_symlink(target, ec);
    if (ec) fail(path, "cannot resolve the link", ec.value());
    target = to.is_absolute() ? to : target.parent_path() / to;
  }
  const fs::path tmp = target.string() + ".tmp." + std::to_string(static_cast<long>(::getpid()));
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) fail(path, "cannot create " + tmp.filename().string(), errno);
  // A file written again keeps its permission bits (a config edited in place stays private).
  if (fs::exists(st)) (void)::fchmod(::fileno(f), static_cast<mode_t>(st.permissions()) & 07777);
  if (const int err = writeAndClose(f, bytes, true)) {
    fs::remove(tmp, ec);
    fail(path, "the write failed", err);
  }
  if (std::rename(tmp.c_str(), target.c_str()) != 0) {
    const int err = errno;
    fs::remove(tmp, ec);
    fail(path, "cannot rename the written file", err);
  }
}

}  // namespace binpick
