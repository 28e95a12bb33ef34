// Fuzz target: the check nbflipd runs on an uploaded mesh part before accepting a job
// (server/MeshUpload: format from the name, element counts from the file's own bookkeeping).
// Properties: it never throws; an accepted mesh has a known format and at least one triangle;
// a refusal says why. The input is the part's bytes; its file name is what a client would send
// for them (fuzz/FuzzSupport.h, meshExtensionFor).
#include <cstdint>
#include <string>

#include "fuzz/FuzzSupport.h"
#include "server/MeshUpload.h"

using namespace nbflip;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view content = fuzz::bytes(data, size);
  const std::string extension = fuzz::meshExtensionFor(content);
  // 2'000'000: nbflipd's default --max-mesh-triangles.
  const server::MeshUploadCheck check =
      server::checkMeshUpload("upload." + extension, content, 2'000'000);
  fuzz::check(check.extension == extension, "the format is the file name's");
  if (check.error.empty()) {
    fuzz::check(check.triangles.has_value() && *check.triangles > 0,
                "an accepted mesh has at least one triangle");
  }
  return 0;
}
