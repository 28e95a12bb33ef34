// One fuzz target's entry point (fuzz/*Fuzz.cpp, chosen by NBFLIP_FUZZ_TARGET) run over its
// regression inputs (tests/regression/<target>/: what fuzzing once found) and its seed corpus
// (fuzz/corpus/<target>/), one test per file. The entry point aborts when a property fails, so
// a crash, a failed property or (under make test-asan) a sanitizer report fails that file's test.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <ostream>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace {

struct Input {
  std::string kind;  ///< "regression" or "corpus"
  std::filesystem::path file;
};

// gtest names a failed case by its parameter: the file, not the struct's bytes.
void PrintTo(const Input& input, std::ostream* os) {
  *os << input.file;
}

std::vector<Input> inputs() {
  const std::filesystem::path root = NBFLIP_SOURCE_DIR;
  std::vector<Input> all;
  for (const auto& [kind, dir] :
       {std::pair{"regression", root / "tests/regression" / NBFLIP_FUZZ_TARGET},
        std::pair{"corpus", root / "fuzz/corpus" / NBFLIP_FUZZ_TARGET}}) {
    std::error_code ec;
    for (const auto& e : std::filesystem::directory_iterator(dir, ec))
      if (e.is_regular_file()) all.push_back({kind, e.path()});
  }
  std::sort(all.begin(), all.end(), [](const Input& a, const Input& b) { return a.file < b.file; });
  return all;
}

std::string testName(const ::testing::TestParamInfo<Input>& info) {
  std::string name = info.param.kind + "_" + info.param.file.filename().string();
  for (char& c : name)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return name;
}

class FuzzInput : public ::testing::TestWithParam<Input> {};

TEST_P(FuzzInput, PassesTheTargetsProperties) {
  std::ifstream in(GetParam().file, std::ios::binary);
  ASSERT_TRUE(in) << GetParam().file;
  const std::vector<char> bytes((std::istreambuf_iterator<char>(in)),
                                std::istreambuf_iterator<char>());
  EXPECT_EQ(
      LLVMFuzzerTestOneInput(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()), 0);
}

INSTANTIATE_TEST_SUITE_P(Files, FuzzInput, ::testing::ValuesIn(inputs()), testName);

// A target with no files would silently test nothing: its corpus must be there.
TEST(FuzzCorpus, IsNotEmpty) {
  const auto all = inputs();
  EXPECT_TRUE(
      std::any_of(all.begin(), all.end(), [](const Input& i) { return i.kind == "corpus"; }))
      << "fuzz/corpus/" << NBFLIP_FUZZ_TARGET << " has no seeds";
}

}  // namespace
