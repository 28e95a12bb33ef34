// Linked into every target of a g++ build with -fsanitize=undefined (CMakeLists.txt): sends
// UBSan's reports to UBSAN_OPTIONS's log_path, as ASan's already go to ASAN_OPTIONS's.
//
// Why by hand: g++ links libasan and libubsan as two shared libraries, each with its own report
// file. Beside libasan, libubsan starts as ASan's plugin and never applies its log_path, and its
// __sanitizer_set_report_path is shadowed by libasan's of the same name, so its reports go to
// stderr whatever the options say -- where make test-asan can lose a child process's report (a
// job process, an nbflip run whose stderr a test discards). clang has one runtime and needs
// none of this. Measured with g++ 12: a signed overflow's report lands in log_path.<pid> with
// this, on stderr without.
#include <dlfcn.h>

#include <cstdlib>
#include <string>

namespace {

__attribute__((constructor)) void sendUbsanReportsToItsLogPath() {
  const char* options = std::getenv("UBSAN_OPTIONS");
  if (options == nullptr) return;
  const std::string text(options);
  const std::string key = "log_path=";
  std::size_t at = text.rfind(key);  // the last one wins, as in the sanitizers' own parser
  if (at == std::string::npos || (at > 0 && text[at - 1] != ':')) return;
  at += key.size();
  // Kept for the process's lifetime: the runtime keeps the pointer.
  static const std::string path = text.substr(at, text.find(':', at) - at);
  void* ubsan = dlopen("libubsan.so.1", RTLD_NOW | RTLD_NOLOAD);
  if (ubsan == nullptr) return;
  using SetReportPath = void (*)(const char*);
  if (auto set = reinterpret_cast<SetReportPath>(dlsym(ubsan, "__sanitizer_set_report_path")))
    set(path.c_str());
}

}  // namespace
