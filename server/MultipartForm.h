#pragma once
// multipart/form-data bodies (RFC 7578) for POST /v1/jobs uploads. Written here because no
// Debian package offers a multipart parser apart from an HTTP server (Boost.Beast has none,
// cpp-httplib keeps its own private); it is bounded so a hostile body cannot make it work or
// allocate beyond the body it is given: the body is already in memory and limited by
// --max-body-bytes, each part is copied once, at most kMaxFormParts parts and kMaxPartHeaderBytes
// of headers per part are read, and every search is linear in the body.
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "server/HttpMessage.h"

namespace nbflip::server {

inline constexpr std::size_t kMaxFormParts = 256;
inline constexpr std::size_t kMaxPartHeaderBytes = 16 * 1024;

/// The boundary parameter of a multipart Content-Type value ("" when there is none or it is
/// not a valid RFC 2046 boundary: 1 to 70 characters).
std::string multipartBoundary(std::string_view contentType);

/// The parts of `body`; throws ApiError 400 "malformed-multipart" naming what is wrong.
std::vector<StoredFormPart> parseMultipart(std::string_view body, std::string_view boundary);

}  // namespace nbflip::server
