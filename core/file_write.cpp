#include "core/file_write.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <system_error>

#include <unistd.h>

namespace binpick {

void writeFileWhole(const std::filesystem::path& path, const std::string& text) {
  const std::filesystem::path tmp =
      path.string() + ".tmp." + std::to_string(static_cast<long>(::getpid()));
  auto fail = [&](const std::string& what, int err) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw std::runtime_error("cannot write '" + path.string() + "': " + what +
                             (err ? std::string(": ") + std::strerror(err) : ""));
  };
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) fail("cannot create " + tmp.filename().string(), errno);
  const bool written = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  int err = written ? 0 : errno;
  if (std::fflush(f) != 0 && !err) err = errno ? errno : EIO;
  if (::fsync(::fileno(f)) != 0 && !err) err = errno;
  if (std::fclose(f) != 0 && !err) err = errno ? errno : EIO;
  if (!written || err) fail("the write failed", err);
  if (std::rename(tmp.c_str(), path.c_str()) != 0) fail("cannot rename the written file", errno);
}

}  // namespace binpick
