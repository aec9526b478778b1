#include "robot_link/secret_file.hpp"

#include <sys/stat.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <iterator>

#include "core/config_io.hpp"

namespace binpick {

std::string readSecretFile(const std::string& path, const std::string& key) {
  const std::string where = "config key '" + key + "': '" + path + "'";
  if (path.empty()) throw ConfigError("config key '" + key + "': empty, the controller needs it");
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw ConfigError(where + ": " + std::strerror(errno));
  if (!S_ISREG(st.st_mode)) throw ConfigError(where + ": not a regular file");
  if ((st.st_mode & (S_IRWXG | S_IRWXO)) != 0) {
    char mode[8];
    std::snprintf(mode, sizeof(mode), "%03o", static_cast<unsigned>(st.st_mode & 0777));
    throw ConfigError(where + ": readable by group or others (mode " + mode + "); chmod 600 it");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(where + ": cannot be read");
  std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (s.size() > 1024) throw ConfigError(where + ": over 1 KB, not a secret file");
  while (!s.empty() &&
         (s.back() == '\n' || s.back() == '\r' || s.back() == ' ' || s.back() == '\t'))
    s.pop_back();
  if (s.size() < 16 || s.size() > 128)
    throw ConfigError(where + ": the secret has " + std::to_string(s.size()) +
                      " bytes, expected 16 to 128");
  return s;
}

}  // namespace binpick
