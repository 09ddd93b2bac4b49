// sha256.hpp: SHA-256 digests (OpenSSL's libcrypto), as lowercase hex.
#pragma once

#include <cstdint>
#include <span>
#include <string>

namespace mocarc {

std::string sha256_hex(std::span<const std::uint8_t> bytes);
std::string sha256_hex(const std::string& bytes);

}  // namespace mocarc
