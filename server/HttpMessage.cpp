#include "server/HttpMessage.h"

#include <httplib.h>

#include <algorithm>
#include <cctype>

#include "server/ApiError.h"
#include "server/JobJson.h"

namespace nbflip::server {

const std::string& HttpRequest::method() const {
  return req_.method;
}

const std::string& HttpRequest::path() const {
  return req_.path;
}

std::string HttpRequest::pathParam(int n) const {
  return static_cast<std::size_t>(n) < req_.matches.size() ? req_.matches.str(n) : std::string();
}

std::string HttpRequest::header(const std::string& name) const {
  return req_.get_header_value(name);
}

bool HttpRequest::hasHeader(const std::string& name) const {
  return req_.has_header(name);
}

std::optional<std::string> HttpRequest::query(const std::string& name) const {
  if (!req_.has_param(name)) return std::nullopt;
  return req_.get_param_value(name);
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

const std::string& HttpRequest::body() const {
  return req_.body;
}

std::vector<FormPart> HttpRequest::parts() const {
  std::vector<FormPart> parts;
  for (const auto& [name, part] : req_.files)
    parts.push_back({name, part.filename, part.content});
  return parts;
}

void HttpResponse::setHeader(std::string name, std::string value) {
  headers.emplace_back(std::move(name), std::move(value));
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
