#pragma once
// A throwaway PostgreSQL cluster for the tests that need a real server (the job-store contract
// suite, the farm tests): Debian's binaries, a temporary directory, a Unix socket and no TCP,
// run as the unprivileged `postgres` user when the tests run as root (initdb refuses root).
// initdb runs once per build tree into a template that each cluster copies, so a test process
// pays for a server start (about a second), not for initdb. Each test gets its own schema.
#include <fcntl.h>
#include <grp.h>
#include <pwd.h>
#include <sys/file.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "server/PgConnection.h"
#include "tests/support/TempDir.h"

namespace nbflip::testing {

class PgCluster {
 public:
  /// The newest /usr/lib/postgresql/N/bin holding initdb and pg_ctl, or "" when none does.
  static std::filesystem::path binDir() {
    std::vector<std::filesystem::path> found;
    std::error_code ec;
    for (const auto& e : std::filesystem::directory_iterator("/usr/lib/postgresql", ec)) {
      const auto bin = e.path() / "bin";
      if (std::filesystem::exists(bin / "initdb") && std::filesystem::exists(bin / "pg_ctl"))
        found.push_back(bin);
    }
    if (found.empty()) return {};
    std::sort(found.begin(), found.end(), [](const auto& a, const auto& b) {
      return std::stoi(a.parent_path().filename().string()) <
             std::stoi(b.parent_path().filename().string());
    });
    return found.back();
  }
  /// Why no cluster can be started here ("" when one can): the only reason tests skip.
  static std::string whyUnavailable() {
    if (binDir().empty())
      return "PostgreSQL server binaries (initdb, pg_ctl) not found under /usr/lib/postgresql; "
             "install the Debian package postgresql (scripts/setup.sh does)";
    if (::geteuid() == 0 && ::getpwnam("postgres") == nullptr)
      return "running as root and there is no 'postgres' user to run the server as (the "
             "Debian package postgresql creates it)";
    return "";
  }

  /// Starts a cluster; throws std::runtime_error (with the server log) when it cannot.
  PgCluster() : dir_("pg") {
    giveToServerUser(dir_.path());
    const auto data = dir_.path() / "db";
    copyTemplate(data);
    start();
  }
  ~PgCluster() { stop(); }
  PgCluster(const PgCluster&) = delete;
  PgCluster& operator=(const PgCluster&) = delete;

  void start() {
    const std::string cmd =
        (binDir() / "pg_ctl").string() + " -D " + data().string() + " -l " + log().string() +
        " -o \"-k " + dir_.path().string() +
        " -p 5432 -c listen_addresses='' -c fsync=off -c "
        "full_page_writes=off -c max_connections=200\" -w -t 60 start > /dev/null";
    if (!runAsServerUser(cmd)) throw std::runtime_error("cannot start PostgreSQL: " + readLog());
    running_ = true;
  }
  /// Like a crash of the database server: connections drop at once. (fsync is off, but the
  /// operating system keeps what was written, so committed transactions survive.)
  void stop() {
    if (!running_) return;
    runAsServerUser((binDir() / "pg_ctl").string() + " -D " + data().string() +
                    " -m immediate -w stop > /dev/null 2>&1");
    running_ = false;
  }

  /// A libpq URI for the database `postgres` with `schema` first on the search path.
  std::string url(const std::string& schema = "public") const {
    return "postgresql:///postgres?host=" + dir_.path().string() +
           "&port=5432&user=postgres&options=-csearch_path%3D" + schema;
  }
  /// A fresh, empty schema (each test's own store); returns its URI.
  std::string freshSchema() {
    static std::atomic<int> counter{0};
    // Appended: g++ 12 at -O3 warns falsely on a literal plus a temporary (GCC bug 105329).
    const std::string schema = std::string("t")
                                   .append(std::to_string(::getpid()))
                                   .append("_")
                                   .append(std::to_string(counter.fetch_add(1)));
    nbflip::server::PgConnection(url()).exec("CREATE SCHEMA " + schema);
    return url(schema);
  }
  std::string readLog() const {
    std::ifstream in(log());
    std::stringstream text;
    text << in.rdbuf();
    return text.str();
  }

 private:
  std::filesystem::path data() const { return dir_.path() / "db"; }
  std::filesystem::path log() const { return dir_.path() / "pg.log"; }

  static bool runAsServerUser(const std::string& cmd) {
    if (::geteuid() != 0) return std::system(cmd.c_str()) == 0;
    std::string quoted = "'";
    for (char c : cmd)
      quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
    quoted += "'";
    return std::system(("su postgres -s /bin/sh -c " + quoted).c_str()) == 0;
  }
  static void giveToServerUser(const std::filesystem::path& p) {
    if (::geteuid() != 0) return;
    const passwd* pw = ::getpwnam("postgres");
    if (pw == nullptr || ::chown(p.c_str(), pw->pw_uid, pw->pw_gid) != 0)
      throw std::runtime_error("cannot give " + p.string() + " to the postgres user");
  }

  /// initdb once per build tree (under a lock: ctest runs tests in parallel), then a copy.
  static void copyTemplate(const std::filesystem::path& to) {
    const std::filesystem::path root =
        std::filesystem::path(NBFLIP_BINARY_DIR) / "tests" / "pg-template";
    std::filesystem::create_directories(root);
    giveToServerUser(root);
    const std::string lockFile = (root / "lock").string();
    const int fd = ::open(lockFile.c_str(), O_CREAT | O_RDWR, 0666);
    if (fd < 0) throw std::runtime_error("cannot open " + lockFile);
    ::flock(fd, LOCK_EX);
    const auto ready = root / "ready";
    const auto templ = root / "db";
    bool ok = std::filesystem::exists(ready);
    if (!ok) {
      std::error_code ec;
      std::filesystem::remove_all(templ, ec);
      ok = runAsServerUser((binDir() / "initdb").string() + " -N -D " + templ.string() +
                           " -A trust -U postgres > /dev/null 2>&1");
      if (ok) std::ofstream(ready) << "initdb done\n";
    }
    ::flock(fd, LOCK_UN);
    ::close(fd);
    if (!ok) throw std::runtime_error("initdb failed into " + templ.string());
    // cp -a keeps the owner and the 0700 mode the server insists on.
    if (std::system(("cp -a " + templ.string() + " " + to.string()).c_str()) != 0)
      throw std::runtime_error("cannot copy the template cluster to " + to.string());
  }

  TempDir dir_;
  bool running_ = false;
};

}  // namespace nbflip::testing
