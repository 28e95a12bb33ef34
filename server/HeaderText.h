#pragma once
// Small helpers for header field text (RFC 9110 section 5.6), shared by the parsers of header
// values (Range, multipart part headers).
#include <string_view>

namespace nbflip::server {

/// `s` without the optional whitespace (spaces and tabs) around it.
inline std::string_view trimOws(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t'))
    s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t'))
    s.remove_suffix(1);
  return s;
}

}  // namespace nbflip::server
