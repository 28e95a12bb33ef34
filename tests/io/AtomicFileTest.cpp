#include "solver/io/AtomicFile.h"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "IoTestUtil.h"
#include "tests/support/FileSizeLimit.h"
#include "tests/support/Files.h"

namespace nbflip {
namespace {

std::size_t entryCount(const std::filesystem::path& dir) {
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir))
    ++n;
  return n;
}

TEST(AtomicFile, WritesContentsAndReturnsSize) {
  testing::TempDir dir;
  const auto path = dir / "a.txt";
  EXPECT_EQ(writeFileAtomically(path, "hello\n"), 6u);
  EXPECT_EQ(testing::readFile(path), "hello\n");
  EXPECT_EQ(writeFileAtomically(path, "replaced"), 8u);  // overwrite goes through a rename too
  EXPECT_EQ(testing::readFile(path), "replaced");
  EXPECT_EQ(entryCount(dir.path()), 1u);
}

TEST(AtomicFile, TemporaryNameIsHiddenSiblingAndGoneAfterwards) {
  testing::TempDir dir;
  const auto path = dir / "frame.vdb";
  std::filesystem::path seen;
  writeAtomically(path, [&](const std::filesystem::path& tmp) {
    seen = tmp;
    std::ofstream(tmp) << "x";
    EXPECT_FALSE(std::filesystem::exists(path));  // nothing under the final name yet
  });
  EXPECT_EQ(seen.parent_path(), dir.path());
  EXPECT_EQ(seen.filename().string().rfind(".frame.vdb.tmp.", 0), 0u) << seen;
  EXPECT_FALSE(std::filesystem::exists(seen));
  EXPECT_EQ(entryCount(dir.path()), 1u);
}

TEST(AtomicFile, ThrowingWriterLeavesNoTempAndNoFinalFile) {
  testing::TempDir dir;
  const auto path = dir / "broken.h5";
  EXPECT_THROW(writeAtomically(path,
                               [](const std::filesystem::path& tmp) {
                                 std::ofstream(tmp) << "half a file";
                                 throw std::runtime_error("disk on fire");
                               }),
               std::runtime_error);
  EXPECT_EQ(entryCount(dir.path()), 0u);
}

TEST(AtomicFile, ThrowingWriterKeepsThePreviousVersion) {
  testing::TempDir dir;
  const auto path = dir / "checkpoint.h5";
  writeFileAtomically(path, "good");
  EXPECT_THROW(writeAtomically(path,
                               [](const std::filesystem::path& tmp) {
                                 std::ofstream(tmp) << "bad";
                                 throw std::runtime_error("interrupted");
                               }),
               std::runtime_error);
  EXPECT_EQ(testing::readFile(path), "good");
  EXPECT_EQ(entryCount(dir.path()), 1u);
}

TEST(AtomicFile, AWritersErrorNamesTheFinalFileNotTheTemporaryOne) {
  testing::TempDir dir;
  const auto path = dir / "surface_0002.vdb";
  try {
    writeAtomically(path, [](const std::filesystem::path& tmp) {
      std::ofstream(tmp) << "half";
      throw std::runtime_error("cannot write '" + tmp.string() + "': No space left on device (" +
                               tmp.filename().string() + ")");
    });
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()),
              "cannot write '" + path.string() + "': No space left on device (surface_0002.vdb)");
  }
  // The same for the library's own writer, on a disk that is really full (a 1-byte file size
  // limit stands for it).
  const auto png = dir / "preview.png";
  {
    testing::FileSizeLimit limit(1);
    try {
      writeFileAtomically(png, std::string(4096, 'x'));
      FAIL() << "expected an error";
    } catch (const std::runtime_error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("'" + png.string() + "'"), std::string::npos) << what;
      EXPECT_EQ(what.find(".tmp."), std::string::npos) << what;
    }
  }
  EXPECT_EQ(entryCount(dir.path()), 0u);
}

TEST(AtomicFile, WriterThatCreatesNothingIsAnError) {
  testing::TempDir dir;
  try {
    writeAtomically(dir / "x.png", [](const std::filesystem::path&) {});
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("produced no file"), std::string::npos) << e.what();
  }
}

TEST(AtomicFile, MissingDirectoryNamesThePath) {
  testing::TempDir dir;
  try {
    writeFileAtomically(dir / "no" / "such" / "dir.txt", "x");
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no/such"), std::string::npos) << e.what();
  }
}

TEST(AtomicFile, AppendLineFromTwoThreadsKeepsLinesWhole) {
  testing::TempDir dir;
  const auto path = dir / "stats.jsonl";
  // Long lines (well past a stdio buffer) so that a non-atomic append would interleave.
  const std::string lineA(5000, 'a');
  const std::string lineB(7000, 'b');
  constexpr int kLines = 400;
  auto writer = [&](const std::string& line) {
    for (int n = 0; n < kLines; ++n)
      appendLine(path, line);
  };
  std::thread ta(writer, lineA);
  std::thread tb(writer, lineB);
  ta.join();
  tb.join();
  std::ifstream in(path);
  std::string line;
  int countA = 0, countB = 0;
  while (std::getline(in, line)) {
    if (line == lineA) {
      ++countA;
    } else if (line == lineB) {
      ++countB;
    } else {
      FAIL() << "torn line of " << line.size() << " characters";
    }
  }
  EXPECT_EQ(countA, kLines);
  EXPECT_EQ(countB, kLines);
}

// A line the disk has room for only in part is taken off again: the file keeps whole lines, and
// the next append after space is freed starts a line of its own instead of gluing onto a torn
// one (a run's stats.jsonl on a full disk lost the next frame's line that way).
TEST(AtomicFile, AShortAppendLeavesOnlyWholeLines) {
  testing::TempDir dir;
  const auto path = dir / "stats.jsonl";
  appendLine(path, "first");
  std::string error;
  {
    const testing::FileSizeLimit fullDisk(std::filesystem::file_size(path) + 10);
    try {
      appendLine(path, std::string(100, 'x'));
    } catch (const std::exception& e) {
      error = e.what();
    }
  }
  EXPECT_NE(error.find("short append"), std::string::npos) << error;
  EXPECT_EQ(error.find("partial line is left"), std::string::npos) << error;
  EXPECT_EQ(testing::readFile(path), "first\n");
  appendLine(path, "third");
  EXPECT_EQ(testing::readFile(path), "first\nthird\n");
}

TEST(AtomicFile, AppendLineToMissingDirectoryThrows) {
  testing::TempDir dir;
  EXPECT_THROW(appendLine(dir / "missing" / "stats.jsonl", "{}"), std::runtime_error);
}

}  // namespace
}  // namespace nbflip
