#include "solver/io/Checkpoint.h"

#include <H5Cpp.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <random>
#include <thread>

#include "IoTestUtil.h"
#include "tests/support/FileSizeLimit.h"

namespace nbflip {
namespace {

/// Random bits everywhere, plus the values a text or double round trip would lose: NaN, -0,
/// infinities, denormals.
CheckpointData randomCheckpoint(bool withAffine) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<float> uni(-3.0f, 3.0f);
  CheckpointData d;
  d.frame = 17;
  d.time = 17.0 / 30.0;
  d.substepCount = 123456789012345ull;
  d.geometry.cells = Vec3i(6, 5, 4);
  d.geometry.h = 0.1 / 3.0;
  d.geometry.origin = Vec3d(-0.5, 0.0, 1.0 / 7.0);
  d.liquidPhi = makeCellField(d.geometry);
  d.pressure = makeCellField(d.geometry);
  d.velocity = MacGrid(d.geometry);
  for (auto& v : d.liquidPhi.array().values())
    v = uni(rng);
  for (auto& v : d.pressure.array().values())
    v = uni(rng) * 1e4f;
  for (int a = 0; a < 3; ++a)
    for (auto& v : d.velocity[a].array().values())
      v = uni(rng);
  d.liquidPhi[0] = std::numeric_limits<float>::quiet_NaN();
  d.liquidPhi[1] = -0.0f;
  d.pressure[2] = std::numeric_limits<float>::denorm_min();
  d.velocity[1][3] = -std::numeric_limits<float>::infinity();
  d.particles.withAffine = withAffine;
  for (int n = 0; n < 257; ++n) {
    d.particles.position.emplace_back(uni(rng), uni(rng), uni(rng));
    d.particles.velocity.emplace_back(uni(rng), uni(rng), uni(rng));
    if (withAffine) d.particles.affine.push_back(Mat3f::Random());
  }
  d.particles.nextId = 1000;  // ids handed out before, to particles that left
  d.particles.numberNew();
  // Any bytes survive, NUL and 0xff included.
  d.sceneJson = R"({"name":"round trip","domain":{"resolution":6}})" + std::string("\0\x01\xff", 3);
  return d;
}

/// Empty vectors are equal without memcmp: their data() may be null, which memcmp must not get
/// even for 0 bytes (UBSan: "null pointer passed as argument 1").
template <class T>
bool sameBits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

void expectIdentical(const CheckpointData& a, const CheckpointData& b) {
  EXPECT_EQ(a.frame, b.frame);
  EXPECT_EQ(std::memcmp(&a.time, &b.time, sizeof(double)), 0);
  EXPECT_EQ(a.substepCount, b.substepCount);
  EXPECT_EQ(a.geometry.cells, b.geometry.cells);
  EXPECT_EQ(std::memcmp(&a.geometry.h, &b.geometry.h, sizeof(double)), 0);
  EXPECT_EQ(a.geometry.origin, b.geometry.origin);
  EXPECT_TRUE(sameBits(a.liquidPhi.array().values(), b.liquidPhi.array().values()));
  EXPECT_TRUE(sameBits(a.pressure.array().values(), b.pressure.array().values()));
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(a.velocity[c].dims(), b.velocity[c].dims());
    EXPECT_TRUE(sameBits(a.velocity[c].array().values(), b.velocity[c].array().values()));
  }
  EXPECT_TRUE(sameBits(a.particles.position, b.particles.position));
  EXPECT_TRUE(sameBits(a.particles.velocity, b.particles.velocity));
  EXPECT_EQ(a.particles.withAffine, b.particles.withAffine);
  EXPECT_TRUE(sameBits(a.particles.affine, b.particles.affine));
  EXPECT_EQ(a.particles.id, b.particles.id);
  EXPECT_EQ(a.particles.nextId, b.particles.nextId);
  EXPECT_EQ(a.sceneJson, b.sceneJson);
}

TEST(Checkpoint, RoundTripIsBitExact) {
  testing::TempDir dir;
  const CheckpointData written = randomCheckpoint(false);
  writeCheckpoint(dir / "checkpoint.h5", written);
  const CheckpointData read = readCheckpoint(dir / "checkpoint.h5");
  expectIdentical(written, read);
  EXPECT_FALSE(read.particles.hasAffine());
  EXPECT_TRUE(std::isnan(read.liquidPhi[0]));
  EXPECT_TRUE(std::signbit(read.liquidPhi[1]));
  EXPECT_EQ(read.liquidPhi.location(), Location::CellCenter);
  EXPECT_EQ(read.velocity.w().location(), Location::FaceZ);
  EXPECT_EQ(read.velocity.geometry().h, written.geometry.h);
}

TEST(Checkpoint, RoundTripWithAffineAndOverwrite) {
  testing::TempDir dir;
  const auto path = dir / "checkpoint.h5";
  writeCheckpoint(path, randomCheckpoint(false));
  const CheckpointData written = randomCheckpoint(true);
  writeCheckpoint(path, written);  // replaces the older checkpoint atomically
  const CheckpointData read = readCheckpoint(path);
  ASSERT_EQ(read.particles.affine.size(), 257u);
  expectIdentical(written, read);
  EXPECT_EQ(read.particles.affine[5], written.particles.affine[5]);
}

TEST(Checkpoint, EmptyParticlesAndStrings) {
  testing::TempDir dir;
  CheckpointData d = randomCheckpoint(false);
  d.particles.clear();
  d.sceneJson.clear();
  writeCheckpoint(dir / "c.h5", d);
  expectIdentical(d, readCheckpoint(dir / "c.h5"));
}

std::string errorOf(const std::filesystem::path& path) {
  try {
    readCheckpoint(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(Checkpoint, MissingCorruptAndTruncatedFilesAreClearErrors) {
  testing::TempDir dir;
  EXPECT_NE(errorOf(dir / "nope.h5").find("does not exist"), std::string::npos);

  std::ofstream(dir / "text.h5") << "this is not HDF5\n";
  const std::string text = errorOf(dir / "text.h5");
  EXPECT_NE(text.find("text.h5"), std::string::npos) << text;
  EXPECT_NE(text.find("not an HDF5 file"), std::string::npos) << text;

  writeCheckpoint(dir / "good.h5", randomCheckpoint(true));
  const auto size = std::filesystem::file_size(dir / "good.h5");
  std::filesystem::copy_file(dir / "good.h5", dir / "cut.h5");
  std::filesystem::resize_file(dir / "cut.h5", size / 2);
  const std::string cut = errorOf(dir / "cut.h5");
  EXPECT_NE(cut.find("cannot read checkpoint"), std::string::npos) << cut;
  EXPECT_NE(cut.find("cut.h5"), std::string::npos) << cut;
  EXPECT_NE(cut.find("corrupt or truncated"), std::string::npos) << cut;

  // A valid HDF5 file that is not a checkpoint.
  { H5::H5File other((dir / "other.h5").string(), H5F_ACC_TRUNC); }
  EXPECT_NE(errorOf(dir / "other.h5").find("not an nbflip checkpoint"), std::string::npos);
}

// HDF5 1.10 leaks the entries of a thread's error stack when the thread ends (see
// ClearsHdf5Errors in H5Files.cpp), so a failed read leaves none behind, on any thread.
TEST(Checkpoint, AFailedReadLeavesNoErrorOnTheThreadsHdf5Stack) {
  testing::TempDir dir;
  writeCheckpoint(dir / "good.h5", randomCheckpoint(false));
  std::filesystem::copy_file(dir / "good.h5", dir / "cut.h5");
  std::filesystem::resize_file(dir / "cut.h5", std::filesystem::file_size(dir / "good.h5") / 2);
  { H5::H5File other((dir / "other.h5").string(), H5F_ACC_TRUNC); }
  std::ofstream(dir / "text.h5") << "this is not HDF5\n";
  for (const char* name : {"cut.h5", "other.h5", "text.h5", "nope.h5"}) {
    ssize_t left = -1;
    std::thread reader([&] {
      EXPECT_FALSE(errorOf(dir / name).empty()) << name;
      left = H5Eget_num(H5E_DEFAULT);
    });
    reader.join();
    EXPECT_EQ(left, 0) << name;
  }
}

// A write the disk refuses fails with the reason, leaves neither the file nor its temporary, and
// leaves no HDF5 file open. When HDF5 wrote to the disk itself, its H5Fclose failed after the
// failed write and kept the file's ID open, and the library's cleanup at exit crashed on that
// ID: `nbflip run` on a full disk printed its error and then died of SIGSEGV (exit 139).
TEST(Checkpoint, AWriteTheDiskRefusesFailsCleanlyAndLeavesNoFileOpen) {
  testing::TempDir dir;
  const CheckpointData data = randomCheckpoint(true);
  std::string error;
  {
    const testing::FileSizeLimit fullDisk(2048);
    try {
      writeCheckpoint(dir / "checkpoint.h5", data);
    } catch (const std::exception& e) {
      error = e.what();
    }
  }
  EXPECT_NE(error.find("File too large"), std::string::npos) << error;
  EXPECT_EQ(
      H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_FILE | H5F_OBJ_DATASET | H5F_OBJ_GROUP | H5F_OBJ_ATTR),
      0);
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
  // With room again, the same write works.
  writeCheckpoint(dir / "checkpoint.h5", data);
  EXPECT_EQ(readCheckpoint(dir / "checkpoint.h5").substepCount, data.substepCount);
}

TEST(Checkpoint, ShapeMismatchIsNamed) {
  testing::TempDir dir;
  const auto path = dir / "checkpoint.h5";
  writeCheckpoint(path, randomCheckpoint(false));
  {
    // Replace the pressure with one of the wrong shape, as a foreign tool might.
    H5::H5File file(path.string(), H5F_ACC_RDWR);
    H5::Group grid = file.openGroup("grid");
    grid.unlink("pressure");
    const hsize_t dims[3] = {4, 5, 7};
    std::vector<float> zeros(4 * 5 * 7, 0.0f);
    grid.createDataSet("pressure", H5::PredType::IEEE_F32LE, H5::DataSpace(3, dims))
        .write(zeros.data(), H5::PredType::NATIVE_FLOAT);
  }
  const std::string e = errorOf(path);
  EXPECT_NE(e.find("'pressure' has shape (4, 5, 7), expected (4, 5, 6)"), std::string::npos) << e;
}

TEST(Checkpoint, InconsistentDataIsRefusedBeforeWriting) {
  testing::TempDir dir;
  CheckpointData d = randomCheckpoint(false);
  d.pressure = makeCellField(testing::unitCube(3));
  EXPECT_THROW(writeCheckpoint(dir / "c.h5", d), std::runtime_error);
  d = randomCheckpoint(true);
  d.particles.affine.pop_back();
  EXPECT_THROW(writeCheckpoint(dir / "c.h5", d), std::runtime_error);
  EXPECT_FALSE(std::filesystem::exists(dir / "c.h5"));
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

}  // namespace
}  // namespace nbflip
