#include "server/JobId.h"

#include <algorithm>

#include "server/Digest.h"

namespace nbflip::server {

std::string newJobId() {
  return randomHex(16);
}

bool isValidJobId(const std::string& id) {
  return id.size() == 32 && std::all_of(id.begin(), id.end(), [](char c) {
           return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
         });
}

}  // namespace nbflip::server
