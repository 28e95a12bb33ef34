#pragma once
// Job ids: random, so that one job's URL says nothing about another's; checked before any lookup
// or path is built from one.
#include <string>

namespace nbflip::server {

/// A fresh random 128-bit job id as 32 lowercase hex digits.
std::string newJobId();
/// True for exactly what newJobId produces.
bool isValidJobId(const std::string& id);

}  // namespace nbflip::server
