#pragma once
/// \file secret_file.hpp
/// The shared secret of the line protocol's HELLO challenge (PROTOCOL.md section 3,
/// "Authentication"), read from the file a config key names. Never logged, never sent.

#include <string>

namespace binpick {

/// Reads the secret: the file's bytes without trailing CR, LF, SP and TAB, 16 to 128 of them (the
/// controller's rule, motoplus/src/bp_config.c). The file must be a regular file readable by its
/// owner only (mode 0600 or 0400, as ssh wants of a private key). Throws ConfigError naming
/// `key` and the file, never quoting the secret.
std::string readSecretFile(const std::string& path, const std::string& key);

}  // namespace binpick
