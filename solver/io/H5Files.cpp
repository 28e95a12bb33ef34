// Every HDF5 include of the io component lives in this translation unit.
#include "solver/io/H5Files.h"

#include <H5Cpp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <mutex>
#include <stdexcept>
#include <string>

#include "solver/io/AtomicFile.h"
#include "solver/io/OutputFrame.h"
#include "solver/scene/SceneJson.h"

namespace nbflip {
namespace {

static_assert(sizeof(Vec3f) == 3 * sizeof(float), "Vec3f arrays must be packed float triples");
static_assert(sizeof(Mat3f) == 9 * sizeof(float), "Mat3f arrays must be packed float nonets");

/// Debian's HDF5 is built thread-safe, but its C++ layer is not covered by that guarantee and
/// nbflipd writes frames of several jobs at once: one lock serialises every HDF5 call of ours.
std::mutex& hdf5Mutex() {
  static std::mutex m;
  return m;
}

/// Empties the calling thread's HDF5 error stack when it goes out of scope. HDF5 1.10 (Debian
/// 12's 1.10.8, built thread-safe) keeps one error stack per thread and, when a thread ends,
/// frees the stack without its entries, so every error description a failed call left there
/// leaks (HDFGroup/hdf5 pull request 4852 fixed it in 1.14.5). Found by make test-asan: 96
/// strings from H5MM_xstrdup, once in a run, from a server thread that had read a bad file.
struct ClearsHdf5Errors {
  ~ClearsHdf5Errors() { H5::Exception::clearErrorStack(); }
};

/// Runs `body` under the HDF5 lock with the library's own error printing off, turning HDF5
/// exceptions into runtime_errors that name the file and what was being done, and leaves the
/// thread's error stack empty.
template <class Body>
auto withHdf5(const std::string& what, const std::filesystem::path& path, const Body& body) {
  std::lock_guard<std::mutex> lock(hdf5Mutex());
  static std::once_flag quiet;
  std::call_once(quiet, [] { H5::Exception::dontPrint(); });
  const ClearsHdf5Errors clears;  // destroyed before the lock is released
  try {
    return body();
  } catch (const H5::Exception& e) {
    throw std::runtime_error(what + " '" + path.string() + "': " + e.getFuncName() + ": " +
                             e.getDetailMsg());
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(what + " '" + path.string() + "': " + e.what());
  }
}

/// Builds an HDF5 file in memory (the core driver without a backing store) and then writes its
/// image to `path` with plain checked writes, outside the HDF5 lock. Why not let HDF5 write to
/// disk: when a write of the library's fails (a full disk), H5Fclose fails too and leaves the
/// file's ID open in a half-closed state, and the library's own cleanup at process exit then
/// crashes on it (`nbflip run` on a full disk printed its error and died of SIGSEGV, exit 139).
/// In memory nothing of HDF5's can fail that way; our write fails with the errno and the file
/// named. Costs one image of the file in memory while it is written (a checkpoint: about
/// 20 bytes a cell and 28 a particle, twice while the image is copied out).
template <class Body>
void writeHdf5File(const std::string& what, const std::filesystem::path& path, const Body& body) {
  std::string image;
  withHdf5(what, path, [&] {
    H5::FileAccPropList access;
    access.setCore(std::size_t{1} << 20, false);  // grows by 1 MiB, never touches the disk
    H5::H5File file(path.string(), H5F_ACC_TRUNC, H5::FileCreatPropList::DEFAULT, access);
    body(file);
    file.flush(H5F_SCOPE_GLOBAL);
    const ssize_t size = H5Fget_file_image(file.getId(), nullptr, 0);
    if (size < 0) throw std::runtime_error("HDF5 gave no image of the file");
    image.resize(static_cast<std::size_t>(size));
    if (H5Fget_file_image(file.getId(), image.data(), image.size()) != size)
      throw std::runtime_error("HDF5 gave a short image of the file");
  });
  try {
    writeFileBytes(path, image);
  } catch (const std::runtime_error& e) {
    // "cannot write checkpoint: cannot write '…': No space left on device"
    throw std::runtime_error(what + ": " + e.what());
  }
}

H5::StrType stringType() {
  H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
  type.setCset(H5T_CSET_UTF8);
  return type;
}

void writeStringAttribute(H5::H5Object& object, const std::string& name, const std::string& value) {
  const H5::StrType type = stringType();
  object.createAttribute(name, type, H5::DataSpace(H5S_SCALAR)).write(type, value);
}

template <class T>
const H5::PredType& nativeType();
template <>
const H5::PredType& nativeType<float>() {
  return H5::PredType::NATIVE_FLOAT;
}
template <>
const H5::PredType& nativeType<double>() {
  return H5::PredType::NATIVE_DOUBLE;
}
template <>
const H5::PredType& nativeType<int>() {
  return H5::PredType::NATIVE_INT;
}
template <>
const H5::PredType& nativeType<std::uint64_t>() {
  return H5::PredType::NATIVE_UINT64;
}
template <>
const H5::PredType& nativeType<unsigned char>() {
  return H5::PredType::NATIVE_UCHAR;
}

/// The on-disk type for a native one: fixed little-endian IEEE / integers so files are portable.
template <class T>
const H5::PredType& fileType() {
  if constexpr (std::is_same_v<T, float>) return H5::PredType::IEEE_F32LE;
  if constexpr (std::is_same_v<T, double>) return H5::PredType::IEEE_F64LE;
  if constexpr (std::is_same_v<T, int>) return H5::PredType::STD_I32LE;
  if constexpr (std::is_same_v<T, std::uint64_t>) return H5::PredType::STD_U64LE;
  if constexpr (std::is_same_v<T, unsigned char>) return H5::PredType::STD_U8LE;
}

template <class T>
void writeScalarAttribute(H5::H5Object& object, const std::string& name, T value) {
  object.createAttribute(name, fileType<T>(), H5::DataSpace(H5S_SCALAR))
      .write(nativeType<T>(), &value);
}

template <class T, std::size_t N>
void writeArrayAttribute(H5::H5Object& object, const std::string& name,
                         const std::array<T, N>& values) {
  const hsize_t dims[1] = {N};
  object.createAttribute(name, fileType<T>(), H5::DataSpace(1, dims))
      .write(nativeType<T>(), values.data());
}

std::array<double, 3> toArray(const Vec3d& v) {
  return {v.x(), v.y(), v.z()};
}
std::array<int, 3> toArray(const Vec3i& v) {
  return {v.x(), v.y(), v.z()};
}

/// A dataset of `dims` (slowest axis first) from contiguous values. Chunked and compressed
/// (shuffle + gzip) when non-empty; HDF5 chunks must not exceed a fixed-size dataset, so an empty
/// one stays contiguous.
template <class T, std::size_t Rank>
H5::DataSet writeDataset(H5::Group& parent, const std::string& name,
                         const std::array<hsize_t, Rank>& dims, const T* values) {
  H5::DSetCreatPropList props;
  const bool empty = std::any_of(dims.begin(), dims.end(), [](hsize_t d) { return d == 0; });
  if (!empty) {
    // Chunks of about 64 Ki values (256 KiB of float32; 16 x 64 x 64 for a grid): big enough to
    // compress well, small enough that a reader slicing one plane or a range of particles does
    // not inflate the whole dataset. Inner axes are capped at 64, the slowest takes the rest.
    constexpr hsize_t kChunkValues = 65536;
    std::array<hsize_t, Rank> chunk;
    hsize_t inner = 1;
    for (std::size_t a = Rank - 1; a > 0; --a) {
      chunk[a] = std::min<hsize_t>(dims[a], 64);
      inner *= chunk[a];
    }
    chunk[0] = std::min<hsize_t>(dims[0], std::max<hsize_t>(1, kChunkValues / inner));
    props.setChunk(static_cast<int>(Rank), chunk.data());
    props.setShuffle();
    props.setDeflate(4);
  }
  H5::DataSet ds = parent.createDataSet(name, fileType<T>(),
                                        H5::DataSpace(static_cast<int>(Rank), dims.data()), props);
  if (!empty) ds.write(values, nativeType<T>());
  return ds;
}

/// (nz, ny, nx): the Array3 storage order (x fastest) is C order with the axes reversed.
template <class T>
H5::DataSet writeField(H5::Group& parent, const std::string& name, const Field3<T>& field) {
  const Vec3i& d = field.dims();
  return writeDataset<T, 3>(
      parent, name,
      {static_cast<hsize_t>(d.z()), static_cast<hsize_t>(d.y()), static_cast<hsize_t>(d.x())},
      field.array().data());
}

const char* locationName(Location loc) {
  switch (loc) {
    case Location::CellCenter:
      return "cell centres (i+1/2, j+1/2, k+1/2) h";
    case Location::FaceX:
      return "x faces (i, j+1/2, k+1/2) h";
    case Location::FaceY:
      return "y faces (i+1/2, j, k+1/2) h";
    case Location::FaceZ:
      return "z faces (i+1/2, j+1/2, k) h";
    case Location::Node:
      return "nodes (i, j, k) h";
  }
  return "";
}

/// A grid dataset users can interpret without our source: units, where samples sit, and the
/// world position of element [0][0][0].
template <class T>
void writeDescribedField(H5::Group& parent, const std::string& name, const Field3<T>& field,
                         const std::string& units, const std::string& description) {
  H5::DataSet ds = writeField(parent, name, field);
  writeStringAttribute(ds, "units", units);
  writeStringAttribute(ds, "description", description);
  writeStringAttribute(ds, "axis_order",
                       "z, y, x: element [k][j][i] is sample (i, j, k), x varies fastest");
  writeStringAttribute(ds, "location", locationName(field.location()));
  writeArrayAttribute(ds, "first_sample_position", toArray(field.position(0, 0, 0)));
}

template <class VecT>
H5::DataSet writeRows(H5::Group& parent, const std::string& name, const std::vector<VecT>& rows,
                      hsize_t columns) {
  return writeDataset<float, 2>(parent, name, {rows.size(), columns},
                                rows.empty() ? nullptr : rows.front().data());
}

void writeFrameAttributes(H5::H5File& file, const FrameInfo& info, UpAxis up) {
  writeScalarAttribute(file, "frame", info.frame);
  writeScalarAttribute(file, "time", info.time);
  writeStringAttribute(file, "scene", info.sceneName);
  writeStringAttribute(file, "method", info.method);
  writeStringAttribute(file, "up_axis", toString(up));
}

std::vector<Vec3f> rotated(const std::vector<Vec3f>& values, UpAxis up) {
  std::vector<Vec3f> out(values.size());
  for (std::size_t n = 0; n < values.size(); ++n)
    out[n] = toOutputFrame(values[n], up);
  return out;
}

/// /id (uint64, N) and its next_id: the particles' stable numbers (Particles::id).
void writeParticleIds(H5::Group& group, const Particles& p) {
  if (!p.hasIds()) {
    throw std::runtime_error(std::to_string(p.size()) + " particles but " +
                             std::to_string(p.id.size()) + " ids");
  }
  H5::DataSet ids = writeDataset<std::uint64_t, 1>(group, "id", {p.id.size()}, p.id.data());
  writeStringAttribute(ids, "description",
                       "stable particle number: the same particle has the same id in every frame");
  writeScalarAttribute(group, "next_id", p.nextId);
}

// ---- reading (checkpoints) ------------------------------------------------------------------

template <class T>
bool storedAs(const H5::DataType& type) {
  const H5T_class_t expected = std::is_floating_point_v<T> ? H5T_FLOAT : H5T_INTEGER;
  return type.getClass() == expected && type.getSize() == sizeof(T);
}

template <class T>
T readScalarAttribute(const H5::H5Object& object, const std::string& name) {
  if (!object.attrExists(name)) throw std::runtime_error("attribute '" + name + "' is missing");
  const H5::Attribute attr = object.openAttribute(name);
  if (!storedAs<T>(attr.getDataType()) || attr.getSpace().getSimpleExtentNpoints() != 1) {
    throw std::runtime_error("attribute '" + name + "' has the wrong type or size");
  }
  T value{};
  attr.read(nativeType<T>(), &value);
  return value;
}

template <class T, std::size_t N>
std::array<T, N> readArrayAttribute(const H5::H5Object& object, const std::string& name) {
  if (!object.attrExists(name)) throw std::runtime_error("attribute '" + name + "' is missing");
  const H5::Attribute attr = object.openAttribute(name);
  if (!storedAs<T>(attr.getDataType()) ||
      attr.getSpace().getSimpleExtentNpoints() != static_cast<hssize_t>(N)) {
    throw std::runtime_error("attribute '" + name + "' has the wrong type or size");
  }
  std::array<T, N> values{};
  attr.read(nativeType<T>(), values.data());
  return values;
}

std::string shapeText(const std::vector<hsize_t>& dims) {
  std::string out = "(";
  for (std::size_t a = 0; a < dims.size(); ++a)
    out += (a ? ", " : "") + std::to_string(dims[a]);
  return out + ")";
}

/// Opens dataset `name` of `parent`, checking that it exists and holds T values.
template <class T>
H5::DataSet openDataset(const H5::Group& parent, const std::string& name) {
  if (!parent.nameExists(name)) throw std::runtime_error("dataset '" + name + "' is missing");
  H5::DataSet ds = parent.openDataSet(name);
  if (!storedAs<T>(ds.getDataType())) {
    throw std::runtime_error("dataset '" + name + "' does not hold " +
                             std::to_string(8 * sizeof(T)) + "-bit values of the expected kind");
  }
  return ds;
}

std::vector<hsize_t> datasetShape(const H5::DataSet& ds) {
  const H5::DataSpace space = ds.getSpace();
  std::vector<hsize_t> dims(static_cast<std::size_t>(space.getSimpleExtentNdims()));
  space.getSimpleExtentDims(dims.data());
  return dims;
}

/// Throws unless dataset `name` has the shape readField gives a float field at `location` of a
/// grid of `cells` (nothing is allocated or read).
void requireFieldShape(const H5::Group& parent, const std::string& name, Location location,
                       const Vec3i& cells) {
  const Vec3i d = storageDims(location, cells);
  const std::vector<hsize_t> expected = {static_cast<hsize_t>(d.z()), static_cast<hsize_t>(d.y()),
                                         static_cast<hsize_t>(d.x())};
  const std::vector<hsize_t> dims = datasetShape(openDataset<float>(parent, name));
  if (dims != expected) {
    throw std::runtime_error("dataset '" + name + "' has shape " + shapeText(dims) + ", expected " +
                             shapeText(expected));
  }
}

/// Reads dataset `name` into `out`, which must already have exactly `expected` elements laid out
/// in `expected` shape (slowest axis first).
template <class T>
void readExact(const H5::Group& parent, const std::string& name,
               const std::vector<hsize_t>& expected, T* out) {
  const H5::DataSet ds = openDataset<T>(parent, name);
  const std::vector<hsize_t> dims = datasetShape(ds);
  if (dims != expected) {
    throw std::runtime_error("dataset '" + name + "' has shape " + shapeText(dims) + ", expected " +
                             shapeText(expected));
  }
  const bool empty = std::any_of(dims.begin(), dims.end(), [](hsize_t d) { return d == 0; });
  if (!empty) ds.read(out, nativeType<T>());
}

/// A 1-D dataset of any length.
template <class T>
std::vector<T> readVector(const H5::Group& parent, const std::string& name) {
  const H5::DataSet ds = openDataset<T>(parent, name);
  const std::vector<hsize_t> dims = datasetShape(ds);
  if (dims.size() != 1) {
    throw std::runtime_error("dataset '" + name + "' has shape " + shapeText(dims) +
                             ", expected one axis");
  }
  std::vector<T> values(dims[0]);
  readExact(parent, name, dims, values.data());
  return values;
}

template <class T>
void readField(const H5::Group& parent, const std::string& name, Field3<T>& field) {
  const Vec3i& d = field.dims();
  readExact(parent, name,
            {static_cast<hsize_t>(d.z()), static_cast<hsize_t>(d.y()), static_cast<hsize_t>(d.x())},
            field.array().data());
}

void writeBytes(H5::Group& parent, const std::string& name, const std::string& bytes) {
  writeDataset<unsigned char, 1>(parent, name, {bytes.size()},
                                 reinterpret_cast<const unsigned char*>(bytes.data()));
}

std::string readBytes(const H5::Group& parent, const std::string& name) {
  const std::vector<unsigned char> bytes = readVector<unsigned char>(parent, name);
  return std::string(bytes.begin(), bytes.end());
}

constexpr const char* kCheckpointFormat = "nbflip checkpoint";
constexpr int kCheckpointVersion = 1;

/// The checkpoint layout of an open file; throws on anything missing or of the wrong shape.
CheckpointData readCheckpointLayout(const H5::H5File& h5) {
  const H5::StrType type = stringType();
  if (!h5.attrExists("format")) throw std::runtime_error("not an nbflip checkpoint");
  std::string format;
  h5.openAttribute("format").read(type, format);
  if (format != kCheckpointFormat) throw std::runtime_error("not an nbflip checkpoint");
  const int version = readScalarAttribute<int>(h5, "version");
  if (version != kCheckpointVersion) {
    throw std::runtime_error("checkpoint version " + std::to_string(version) +
                             " is not supported (this build reads version " +
                             std::to_string(kCheckpointVersion) + ")");
  }
  CheckpointData data;
  data.frame = readScalarAttribute<int>(h5, "frame");
  data.time = readScalarAttribute<double>(h5, "time");
  data.substepCount = readScalarAttribute<std::uint64_t>(h5, "substep_count");
  // Checkpoints written before December 2026 also hold "rng_state" and "emitter_carry", which
  // nothing ever filled (seeding is hashed, emitters fill their shape): they are not read.
  data.sceneJson = readBytes(h5, "scene_json");
  if (h5.nameExists("volume_account"))
    data.volumeAccount = readVector<double>(h5, "volume_account");

  if (!h5.nameExists("grid")) throw std::runtime_error("group 'grid' is missing");
  const H5::Group grid = h5.openGroup("grid");
  const auto cells = readArrayAttribute<int, 3>(grid, "cells");
  const auto origin = readArrayAttribute<double, 3>(grid, "origin");
  data.geometry.cells = Vec3i(cells[0], cells[1], cells[2]);
  data.geometry.h = readScalarAttribute<double>(grid, "cell_size");
  data.geometry.origin = Vec3d(origin[0], origin[1], origin[2]);
  if ((data.geometry.cells.array() < 1).any() || !(data.geometry.h > 0.0) ||
      !std::isfinite(data.geometry.h) || !data.geometry.origin.allFinite()) {
    throw std::runtime_error("grid has no cells, a non-positive cell size or a non-finite origin");
  }
  // The sizes below come from the file and decide what is allocated: a damaged 40 KB file must
  // not cost gigabytes (or overflow). Every checkpoint was written by a run of a scene within the
  // hard scene limits, and its datasets must have the grid's shapes before anything is allocated.
  const SceneLimits limits;
  const double cellCount = data.geometry.cells.cast<double>().prod();
  if ((data.geometry.cells.array() > limits.maxResolution).any() || cellCount > limits.maxCells) {
    throw std::runtime_error("grid of " +
                             shapeText({hsize_t(cells[0]), hsize_t(cells[1]), hsize_t(cells[2])}) +
                             " cells is beyond the scene limits");
  }
  const char* names[3] = {"u", "v", "w"};
  requireFieldShape(grid, "liquid_phi", Location::CellCenter, data.geometry.cells);
  requireFieldShape(grid, "pressure", Location::CellCenter, data.geometry.cells);
  for (int a = 0; a < 3; ++a)
    requireFieldShape(grid, names[a], faceLocation(a), data.geometry.cells);
  data.liquidPhi = makeCellField(data.geometry);
  data.pressure = makeCellField(data.geometry);
  data.velocity = MacGrid(data.geometry);
  readField(grid, "liquid_phi", data.liquidPhi);
  readField(grid, "pressure", data.pressure);
  for (int a = 0; a < 3; ++a)
    readField(grid, names[a], data.velocity[a]);

  if (!h5.nameExists("particles")) throw std::runtime_error("group 'particles' is missing");
  const H5::Group particles = h5.openGroup("particles");
  const std::vector<hsize_t> shape = datasetShape(openDataset<float>(particles, "position"));
  if (shape.size() != 2 || shape[1] != 3) {
    throw std::runtime_error("dataset 'position' has shape " + shapeText(shape) +
                             ", expected (N, 3)");
  }
  const hsize_t n = shape[0];
  // Seeding puts at most 64 per cell (particles_per_cell); twice that leaves room for emitters.
  if (static_cast<double>(n) > 128.0 * cellCount) {
    throw std::runtime_error("dataset 'position' holds " + std::to_string(n) +
                             " particles, more than 128 per cell of the grid");
  }
  Particles& p = data.particles;
  p.position.resize(n);
  p.velocity.resize(n);
  readExact(particles, "position", {n, 3}, p.position.empty() ? nullptr : p.position[0].data());
  readExact(particles, "velocity", {n, 3}, p.velocity.empty() ? nullptr : p.velocity[0].data());
  if (particles.nameExists("id")) {
    p.id.resize(n);
    readExact(particles, "id", {n}, p.id.data());
    p.nextId = readScalarAttribute<std::uint64_t>(particles, "next_id");
  } else {
    // Written before particles had ids: number them now, as a fresh seeding would.
    p.numberNew();
  }
  p.withAffine = readScalarAttribute<int>(particles, "with_affine") != 0;
  if (p.withAffine) {
    p.affine.resize(n);
    readExact(particles, "affine", {n, 3, 3}, p.affine.empty() ? nullptr : p.affine[0].data());
  }
  return data;
}

}  // namespace

void writeFieldsH5(const std::filesystem::path& path, const FrameInfo& info, const FrameData& data,
                   UpAxis up) {
  const GridGeometry g = toOutputFrame(data.liquidPhi.geometry(), up);
  // The MAC components of the output frame: (u, v, w) -> (u, -w, v) when z is up.
  const bool zUp = up == UpAxis::Z;
  const FaceField u = toOutputFrame(data.velocity[0], up);
  const FaceField v = toOutputFrame(data.velocity[zUp ? 2 : 1], up, zUp ? -1.0f : 1.0f);
  const FaceField w = toOutputFrame(data.velocity[zUp ? 1 : 2], up);
  const FaceField* faces[3] = {&u, &v, &w};
  writeHdf5File("cannot write fields file", path, [&](H5::H5File& file) {
    writeFrameAttributes(file, info, up);
    writeScalarAttribute(file, "cell_size", g.h);
    writeArrayAttribute(file, "origin", toArray(g.origin));
    writeArrayAttribute(file, "cells", toArray(g.cells));
    writeStringAttribute(file, "units",
                         "SI: length m, time s, velocity m/s, pressure Pa; origin is the grid's "
                         "minimum corner, cells are nx, ny, nz");
    writeDescribedField(file, "phi", toOutputFrame(data.liquidPhi, up), "m",
                        "liquid signed distance, negative inside the liquid");
    writeDescribedField(file, "pressure", toOutputFrame(data.pressure, up), "Pa",
                        "pressure, 0 in air");
    H5::Group vel = file.createGroup("velocity");
    writeStringAttribute(vel, "units", "m/s");
    const char* names[3] = {"u", "v", "w"};
    for (int a = 0; a < 3; ++a) {
      writeDescribedField(vel, names[a], *faces[a], "m/s",
                          std::string("MAC face velocity component ") + "xyz"[a]);
    }
    writeDescribedField(file, "solid_phi", toOutputFrame(data.solidPhi, up), "m",
                        "obstacle signed distance, negative inside solids, +large without any");
  });
}

void writeParticlesH5(const std::filesystem::path& path, const FrameInfo& info,
                      const Particles& particles, UpAxis up) {
  if (particles.velocity.size() != particles.size()) {
    throw std::runtime_error("particles file '" + path.string() +
                             "': " + std::to_string(particles.size()) + " positions but " +
                             std::to_string(particles.velocity.size()) + " velocities");
  }
  writeHdf5File("cannot write particles file", path, [&](H5::H5File& file) {
    writeFrameAttributes(file, info, up);
    writeScalarAttribute(file, "count", static_cast<std::uint64_t>(particles.size()));
    writeStringAttribute(file, "units", "SI: position m, velocity m/s");
    H5::DataSet pos = writeRows(file, "position", rotated(particles.position, up), 3);
    writeStringAttribute(pos, "units", "m");
    H5::DataSet vel = writeRows(file, "velocity", rotated(particles.velocity, up), 3);
    writeStringAttribute(vel, "units", "m/s");
    writeParticleIds(file, particles);
  });
}

}  // namespace nbflip

namespace nbflip {

void writeCheckpointH5(const std::filesystem::path& file, const CheckpointData& data) {
  writeHdf5File("cannot write checkpoint", file, [&](H5::H5File& h5) {
    writeStringAttribute(h5, "format", kCheckpointFormat);
    writeScalarAttribute(h5, "version", kCheckpointVersion);
    writeScalarAttribute(h5, "frame", data.frame);
    writeScalarAttribute(h5, "time", data.time);
    writeScalarAttribute(h5, "substep_count", data.substepCount);
    writeBytes(h5, "scene_json", data.sceneJson);
    writeDataset<double, 1>(h5, "volume_account", {data.volumeAccount.size()},
                            data.volumeAccount.data());

    H5::Group grid = h5.createGroup("grid");
    writeArrayAttribute(grid, "cells", toArray(data.geometry.cells));
    writeScalarAttribute(grid, "cell_size", data.geometry.h);
    writeArrayAttribute(grid, "origin", toArray(data.geometry.origin));
    writeField(grid, "liquid_phi", data.liquidPhi);
    writeField(grid, "pressure", data.pressure);
    const char* names[3] = {"u", "v", "w"};
    for (int a = 0; a < 3; ++a)
      writeField(grid, names[a], data.velocity[a]);

    const Particles& p = data.particles;
    H5::Group particles = h5.createGroup("particles");
    writeRows(particles, "position", p.position, 3);
    writeRows(particles, "velocity", p.velocity, 3);
    writeParticleIds(particles, p);
    writeScalarAttribute(particles, "with_affine", p.hasAffine() ? 1 : 0);
    if (p.hasAffine()) {
      // Eigen's column-major storage as is: element [n][c][r] is C(r, c) of particle n.
      writeDataset<float, 3>(particles, "affine", {p.affine.size(), 3, 3},
                             p.affine.empty() ? nullptr : p.affine.front().data());
    }
  });
}

CheckpointData readCheckpointH5(const std::filesystem::path& path) {
  return withHdf5("cannot read checkpoint", path, [&] {
    if (!H5::H5File::isHdf5(path.string())) throw std::runtime_error("not an HDF5 file");
    try {
      return readCheckpointLayout(H5::H5File(path.string(), H5F_ACC_RDONLY));
    } catch (const H5::Exception& e) {
      // A file that starts like HDF5 but fails inside the library was cut short or damaged.
      throw std::runtime_error("corrupt or truncated HDF5 file (" + e.getFuncName() + ": " +
                               e.getDetailMsg() + ")");
    }
  });
}

}  // namespace nbflip
