#include "server/MultipartForm.h"

#include <strings.h>

#include <algorithm>
#include <cctype>

#include "server/ApiError.h"
#include "server/HeaderText.h"

namespace nbflip::server {

namespace {

[[noreturn]] void malformed(const std::string& why) {
  throw ApiError(400, "malformed-multipart", "the multipart/form-data body " + why);
}

bool startsWithNoCase(std::string_view s, std::string_view prefix) {
  return s.size() >= prefix.size() && ::strncasecmp(s.data(), prefix.data(), prefix.size()) == 0;
}

/// The value of parameter `name` in "form-data; name="x"; filename="y"" (quoted or token);
/// `found` says whether it was there at all.
std::string parameter(std::string_view header, std::string_view name, bool& found) {
  found = false;
  std::size_t i = header.find(';');
  while (i != std::string_view::npos && i < header.size()) {
    std::string_view rest = trimOws(header.substr(i + 1));
    const auto eq = rest.find('=');
    if (eq == std::string_view::npos) return "";
    const std::string_view key = trimOws(rest.substr(0, eq));
    std::string_view value = trimOws(rest.substr(eq + 1));
    std::string text;
    std::size_t consumed = 0;
    if (!value.empty() && value.front() == '"') {
      std::size_t j = 1;
      for (; j < value.size() && value[j] != '"'; ++j) {
        if (value[j] == '\\' && j + 1 < value.size()) ++j;
        text += value[j];
      }
      consumed = std::min(value.size(), j + 1);
    } else {
      consumed = std::min(value.find(';'), value.size());
      text = std::string(trimOws(value.substr(0, consumed)));
    }
    if (key.size() == name.size() && ::strncasecmp(key.data(), name.data(), name.size()) == 0) {
      found = true;
      return text;
    }
    const std::size_t offset = static_cast<std::size_t>(value.data() - header.data()) + consumed;
    i = header.find(';', offset);
  }
  return "";
}

}  // namespace

std::string multipartBoundary(std::string_view contentType) {
  bool found = false;
  std::string boundary = parameter(contentType, "boundary", found);
  if (!found || boundary.empty() || boundary.size() > 70) return "";
  return boundary;
}

std::vector<StoredFormPart> parseMultipart(std::string_view body, std::string_view boundary) {
  const std::string delimiter = "--" + std::string(boundary);
  // The first delimiter may start the body; every later one follows a CRLF.
  std::size_t at =
      body.substr(0, delimiter.size()) == delimiter ? 0 : body.find("\r\n" + delimiter);
  if (at == std::string_view::npos) malformed("has no part delimited by its boundary");
  at += at == 0 ? delimiter.size() : delimiter.size() + 2;
  const std::string next = "\r\n" + delimiter;
  std::vector<StoredFormPart> parts;
  while (true) {
    if (body.substr(at, 2) == "--") return parts;  // the close delimiter
    // Transport padding, then the CRLF that ends the delimiter line.
    while (at < body.size() && (body[at] == ' ' || body[at] == '\t'))
      ++at;
    if (body.substr(at, 2) != "\r\n") malformed("has a boundary line that does not end in CRLF");
    at += 2;
    if (parts.size() == kMaxFormParts)
      malformed("has more than " + std::to_string(kMaxFormParts) + " parts");
    const std::size_t headersEnd = body.find("\r\n\r\n", at);
    const std::size_t headerBytes =
        headersEnd == std::string_view::npos ? body.size() - at : headersEnd - at;
    if (headerBytes > kMaxPartHeaderBytes)
      malformed("has a part whose headers exceed " + std::to_string(kMaxPartHeaderBytes) +
                " bytes");
    if (headersEnd == std::string_view::npos) malformed("has a part whose headers never end");
    StoredFormPart part;
    bool named = false;
    std::string_view headers = body.substr(at, headersEnd - at);
    while (!headers.empty()) {
      const auto eol = headers.find("\r\n");
      const std::string_view line = headers.substr(0, eol);
      headers = eol == std::string_view::npos ? std::string_view() : headers.substr(eol + 2);
      if (startsWithNoCase(line, "content-disposition:")) {
        const std::string_view value = trimOws(line.substr(20));
        if (!startsWithNoCase(value, "form-data"))
          malformed("has a part whose Content-Disposition is not form-data");
        part.name = parameter(value, "name", named);
        bool hasFile = false;
        part.filename = parameter(value, "filename", hasFile);
      } else if (startsWithNoCase(line, "content-type:")) {
        part.contentType = std::string(trimOws(line.substr(13)));
      }
    }
    if (!named || part.name.empty()) malformed("has a part without a name");
    const std::size_t contentStart = headersEnd + 4;
    const std::size_t contentEnd = body.find(next, contentStart);
    if (contentEnd == std::string_view::npos) malformed("ends before its close delimiter");
    part.content = std::string(body.substr(contentStart, contentEnd - contentStart));
    parts.push_back(std::move(part));
    at = contentEnd + next.size();
  }
}

}  // namespace nbflip::server
