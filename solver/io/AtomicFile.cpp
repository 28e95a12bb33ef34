#include "solver/io/AtomicFile.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <system_error>

namespace nbflip {
namespace {

std::runtime_error systemError(const std::string& what, const std::filesystem::path& path) {
  return std::runtime_error(what + " '" + path.string() + "': " + std::strerror(errno));
}

/// A name no other writer uses at the same time: the process id separates processes, the counter
/// separates threads and repeated writes inside one process. The leading dot keeps it out of
/// directory listings that users (and the daemon's frame listing) look at.
std::filesystem::path temporarySibling(const std::filesystem::path& path) {
  static std::atomic<std::uint64_t> counter{0};
  // Appended: g++ 12 at -O3 warns falsely on a literal plus a temporary (GCC bug 105329).
  std::string name = ".";
  name.append(path.filename().string()).append(".tmp.").append(std::to_string(::getpid()));
  name.append(".").append(std::to_string(counter++));
  return path.parent_path() / name;
}

/// `message` with the temporary file's name replaced by the final one wherever it occurs (as a
/// whole path or a bare name, it is the same hidden sibling): the temporary name is an
/// implementation detail, gone by the time the error is read, the final name is the file the user
/// asked for.
std::string naming(std::string message, const std::filesystem::path& tmp,
                   const std::filesystem::path& path) {
  const std::string from = tmp.filename().string(), to = path.filename().string();
  for (std::size_t at = message.find(from); at != std::string::npos;
       at = message.find(from, at + to.size()))
    message.replace(at, from.size(), to);
  return message;
}

/// Data must reach the disk before the rename makes it visible under its final name; otherwise a
/// crash right after the rename can leave an empty file there (ext4 delayed allocation).
void syncFile(const std::filesystem::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw systemError("cannot open for fsync", path);
  const int rc = ::fsync(fd);
  const int savedErrno = errno;
  ::close(fd);
  errno = savedErrno;
  if (rc != 0) throw systemError("fsync failed for", path);
}

/// Makes the rename itself durable. Some file systems refuse fsync on a directory; the rename
/// has happened either way, so failure here is not an error.
void syncDirectory(const std::filesystem::path& dir) {
  const int fd = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}

}  // namespace

std::uint64_t writeAtomically(const std::filesystem::path& path,
                              const std::function<void(const std::filesystem::path& tmp)>& write) {
  if (path.filename().empty()) {
    throw std::runtime_error("writeAtomically: '" + path.string() + "' names no file");
  }
  const std::filesystem::path tmp = temporarySibling(path);
  try {
    write(tmp);
    if (!std::filesystem::exists(tmp)) {
      throw std::runtime_error("writer for '" + path.string() + "' produced no file");
    }
    syncFile(tmp);
    std::filesystem::rename(tmp, path);
  } catch (const std::exception& e) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw std::runtime_error(naming(e.what(), tmp, path));
  } catch (...) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw;
  }
  syncDirectory(path.parent_path());
  return std::filesystem::file_size(path);
}

void writeFileBytes(const std::filesystem::path& path, const std::string& contents) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw systemError("cannot create", path);
  std::size_t done = 0;
  while (done < contents.size()) {
    const ssize_t n = ::write(fd, contents.data() + done, contents.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      // write(2) returns 0 only for a zero-length request, so n <= 0 here carries an errno.
      const int savedErrno = n < 0 ? errno : EIO;
      ::close(fd);
      errno = savedErrno;
      throw systemError("cannot write", path);
    }
    done += static_cast<std::size_t>(n);
  }
  if (::close(fd) != 0) throw systemError("cannot write", path);
}

std::uint64_t writeFileAtomically(const std::filesystem::path& path, const std::string& contents) {
  return writeAtomically(path,
                         [&](const std::filesystem::path& tmp) { writeFileBytes(tmp, contents); });
}

void appendLine(const std::filesystem::path& path, const std::string& line) {
  // O_APPEND makes the kernel seek to the end and write in one step, so lines appended by
  // concurrent writers (threads or processes) never interleave inside a line.
  const std::string record = line + '\n';
  const int fd = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) throw systemError("cannot open for appending", path);
  ssize_t written;
  do {
    written = ::write(fd, record.data(), record.size());
  } while (written < 0 && errno == EINTR);
  const int savedErrno = errno;
  if (written >= 0 && static_cast<std::size_t>(written) != record.size()) {
    // A short write (a full disk): cut the torn line off again, so the file keeps whole lines
    // and a later append (after space is freed) does not glue its line to the fragment. The
    // fragment is the file's last `written` bytes when this is the file's only writer, as a
    // run's stats.jsonl is.
    const off_t end = ::lseek(fd, 0, SEEK_END);
    const bool cut = end >= written && ::ftruncate(fd, end - written) == 0;
    ::close(fd);
    throw std::runtime_error("short append to '" + path.string() + "' (" + std::to_string(written) +
                             " of " + std::to_string(record.size()) + " bytes; disk full?)" +
                             (cut ? "" : "; the partial line is left in the file"));
  }
  ::close(fd);
  if (written < 0) {
    errno = savedErrno;
    throw systemError("cannot append to", path);
  }
}

}  // namespace nbflip
