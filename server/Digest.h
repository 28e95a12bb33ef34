#pragma once
// Hex digests over OpenSSL: the body hash of an idempotent submission and random job ids.
#include <cstddef>
#include <string>
#include <string_view>

namespace nbflip::server {

/// Lowercase hex of the SHA-256 of `data`.
std::string sha256Hex(std::string_view data);
/// Lowercase hex of `bytes` bytes from OpenSSL's CSPRNG.
std::string randomHex(std::size_t bytes);

}  // namespace nbflip::server
