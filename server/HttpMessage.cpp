#include "server/HttpMessage.h"

#include <strings.h>

#include <algorithm>
#include <cctype>

#include "server/ApiError.h"
#include "server/JobJson.h"

namespace nbflip::server {

namespace {

int hexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

/// %XX escapes become their byte (a malformed escape stays as sent); in a query '+' is a space.
std::string percentDecode(std::string_view s, bool plusIsSpace) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%' && i + 2 < s.size() && hexValue(s[i + 1]) >= 0 && hexValue(s[i + 2]) >= 0) {
      out += static_cast<char>(hexValue(s[i + 1]) * 16 + hexValue(s[i + 2]));
      i += 2;
    } else if (plusIsSpace && s[i] == '+') {
      out += ' ';
    } else {
      out += s[i];
    }
  }
  return out;
}

bool sameName(const std::string& a, const std::string& b) {
  return a.size() == b.size() && ::strncasecmp(a.data(), b.data(), a.size()) == 0;
}

}  // namespace

void HttpRequest::setHead(std::string method, const std::string& target,
                          std::vector<std::pair<std::string, std::string>> headers,
                          std::string remote) {
  method_ = std::move(method);
  headers_ = std::move(headers);
  remote_ = std::move(remote);
  const auto mark = target.find('?');
  path_ = percentDecode(std::string_view(target).substr(0, mark), false);
  query_.clear();
  if (mark == std::string::npos) return;
  std::string_view rest = std::string_view(target).substr(mark + 1);
  while (!rest.empty()) {
    const auto amp = rest.find('&');
    const std::string_view item = rest.substr(0, amp);
    rest = amp == std::string_view::npos ? std::string_view() : rest.substr(amp + 1);
    if (item.empty()) continue;
    const auto eq = item.find('=');
    query_.emplace(percentDecode(item.substr(0, eq), true),
                   eq == std::string_view::npos ? "" : percentDecode(item.substr(eq + 1), true));
  }
}

void HttpRequest::setParts(std::vector<StoredFormPart> parts) {
  std::stable_sort(
      parts.begin(), parts.end(),
      [](const StoredFormPart& a, const StoredFormPart& b) { return a.name < b.name; });
  parts_ = std::move(parts);
}

std::string HttpRequest::pathParam(int n) const {
  return n >= 1 && static_cast<std::size_t>(n) <= params_.size() ? params_[n - 1] : std::string();
}

const std::string* HttpRequest::findHeader(const std::string& name) const {
  for (const auto& [key, value] : headers_)
    if (sameName(key, name)) return &value;
  return nullptr;
}

std::string HttpRequest::header(const std::string& name) const {
  const std::string* value = findHeader(name);
  return value ? *value : std::string();
}

bool HttpRequest::hasHeader(const std::string& name) const {
  return findHeader(name) != nullptr;
}

std::optional<std::string> HttpRequest::query(const std::string& name) const {
  const auto it = query_.find(name);
  if (it == query_.end()) return std::nullopt;
  return it->second;
}

std::string HttpRequest::mediaType() const {
  std::string type = header("Content-Type");
  type = type.substr(0, type.find(';'));
  type.erase(
      std::remove_if(type.begin(), type.end(), [](unsigned char c) { return std::isspace(c); }),
      type.end());
  std::transform(type.begin(), type.end(), type.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return type;
}

std::vector<FormPart> HttpRequest::parts() const {
  std::vector<FormPart> parts;
  for (const StoredFormPart& part : parts_)
    parts.push_back({part.name, part.filename, part.content});
  return parts;
}

void HttpResponse::setHeader(std::string name, std::string value) {
  headers.emplace_back(std::move(name), std::move(value));
}

bool HttpResponse::hasHeader(const std::string& name) const {
  return std::any_of(headers.begin(), headers.end(),
                     [&](const auto& h) { return sameName(h.first, name); });
}

void HttpResponse::sendJson(int s, const nlohmann::json& j) {
  status = s;
  contentType = "application/json";
  body = dumpJson(j);
}

void HttpResponse::sendProblem(const ApiError& e) {
  status = e.status;
  for (const auto& [name, value] : e.headers)
    setHeader(name, value);
  contentType = kProblemMediaType;
  body = dumpJson(problemBody(e.status, e.slug, e.detail, e.errors));
}

}  // namespace nbflip::server
