#include "solver/io/H5Files.h"

#include <H5Cpp.h>
#include <gtest/gtest.h>

#include "IoTestUtil.h"
#include "solver/io/FrameWriter.h"

namespace nbflip {
namespace {

/// A non-cubic grid so a wrong axis order cannot pass, and a value per sample that encodes its
/// index: v(i,j,k) = base + i + 100 j + 10000 k.
GridGeometry oddGrid() {
  GridGeometry g;
  g.cells = Vec3i(10, 12, 14);
  g.h = 0.05;
  g.origin = Vec3d(-0.2, 0.1, 0.3);
  return g;
}

template <class T>
void fillIndexCode(Field3<T>& f, float base) {
  for (int k = 0; k < f.dims().z(); ++k)
    for (int j = 0; j < f.dims().y(); ++j)
      for (int i = 0; i < f.dims().x(); ++i)
        f(i, j, k) = base + i + 100.0f * j + 10000.0f * k;
}

std::string stringAttribute(const H5::H5Object& o, const std::string& name) {
  std::string s;
  const H5::Attribute a = o.openAttribute(name);
  a.read(a.getStrType(), s);
  return s;
}

template <class T>
T scalarAttribute(const H5::H5Object& o, const std::string& name, const H5::PredType& type) {
  T v{};
  o.openAttribute(name).read(type, &v);
  return v;
}

std::vector<hsize_t> shapeOf(const H5::DataSet& ds) {
  const H5::DataSpace s = ds.getSpace();
  std::vector<hsize_t> dims(s.getSimpleExtentNdims());
  s.getSimpleExtentDims(dims.data());
  return dims;
}

bool hasDeflate(const H5::DataSet& ds) {
  const H5::DSetCreatPropList p = ds.getCreatePlist();
  if (p.getLayout() != H5D_CHUNKED) return false;
  for (int n = 0; n < p.getNfilters(); ++n) {
    unsigned flags = 0, config = 0;
    size_t count = 0;
    char name[64];
    if (p.getFilter(n, flags, count, nullptr, sizeof name, name, config) == H5Z_FILTER_DEFLATE)
      return true;
  }
  return false;
}

TEST(FieldsH5, ShapesAxisOrderAttributesAndValues) {
  testing::TempDir dir;
  const GridGeometry g = oddGrid();
  CellField phi = makeCellField(g), pressure = makeCellField(g);
  fillIndexCode(phi, 0.0f);
  fillIndexCode(pressure, 0.5f);
  MacGrid vel(g);
  for (int a = 0; a < 3; ++a)
    fillIndexCode(vel[a], 0.25f * (a + 1));
  NodeField solid = makeNodeField(g);
  fillIndexCode(solid, -1.0f);
  const Particles particles;
  const FrameInfo info{3, 0.1, "odd", "flip"};
  const auto path = dir / "fields_0003.h5";
  writeFieldsH5(path, info, FrameData{phi, vel, pressure, solid, particles, 0.15});

  H5::H5File file(path.string(), H5F_ACC_RDONLY);
  EXPECT_DOUBLE_EQ(scalarAttribute<double>(file, "cell_size", H5::PredType::NATIVE_DOUBLE), 0.05);
  EXPECT_DOUBLE_EQ(scalarAttribute<double>(file, "time", H5::PredType::NATIVE_DOUBLE), 0.1);
  EXPECT_EQ(scalarAttribute<int>(file, "frame", H5::PredType::NATIVE_INT), 3);
  double origin[3];
  file.openAttribute("origin").read(H5::PredType::NATIVE_DOUBLE, origin);
  EXPECT_DOUBLE_EQ(origin[0], -0.2);
  EXPECT_DOUBLE_EQ(origin[1], 0.1);
  EXPECT_DOUBLE_EQ(origin[2], 0.3);
  EXPECT_NE(stringAttribute(file, "units").find("Pa"), std::string::npos);
  EXPECT_EQ(stringAttribute(file, "method"), "flip");

  struct Expect {
    const char* name;
    std::vector<hsize_t> shape;
    const char* units;
    const Field3<float>* field;
  };
  const Expect expected[] = {
      {"/phi", {14, 12, 10}, "m", &phi},
      {"/pressure", {14, 12, 10}, "Pa", &pressure},
      {"/velocity/u", {14, 12, 11}, "m/s", &vel[0]},
      {"/velocity/v", {14, 13, 10}, "m/s", &vel[1]},
      {"/velocity/w", {15, 12, 10}, "m/s", &vel[2]},
      {"/solid_phi", {15, 13, 11}, "m", &solid},
  };
  for (const Expect& e : expected) {
    SCOPED_TRACE(e.name);
    const H5::DataSet ds = file.openDataSet(e.name);
    EXPECT_EQ(shapeOf(ds), e.shape);
    EXPECT_EQ(ds.getDataType().getSize(), 4u);
    EXPECT_EQ(ds.getDataType().getClass(), H5T_FLOAT);
    EXPECT_EQ(stringAttribute(ds, "units"), e.units);
    EXPECT_EQ(stringAttribute(ds, "axis_order").rfind("z, y, x", 0), 0u);
    EXPECT_TRUE(hasDeflate(ds));
    std::vector<float> values(e.field->size());
    ds.read(values.data(), H5::PredType::NATIVE_FLOAT);
    // Element [k][j][i] is sample (i, j, k): check one interior sample by its code.
    const std::size_t nx = e.shape[2], ny = e.shape[1];
    const int i = 7, j = 9, k = 11;
    EXPECT_EQ(values[i + nx * (j + ny * k)], (*e.field)(i, j, k));
    EXPECT_EQ(values, e.field->array().values());
    double first[3];
    ds.openAttribute("first_sample_position").read(H5::PredType::NATIVE_DOUBLE, first);
    const Vec3d p0 = e.field->position(0, 0, 0);
    EXPECT_DOUBLE_EQ(first[0], p0.x());
    EXPECT_DOUBLE_EQ(first[2], p0.z());
  }
  EXPECT_NE(stringAttribute(file.openDataSet("/velocity/u"), "location").find("x faces"),
            std::string::npos);
}

TEST(ParticlesH5, RoundTripAndEmpty) {
  testing::TempDir dir;
  Particles p;
  for (int n = 0; n < 1000; ++n) {
    p.add(Vec3f(0.001f * n, 0.5f - 0.0003f * n, 1.0f / (n + 1)), Vec3f(n, -n, 0.5f * n));
  }
  const FrameInfo info{12, 0.4, "drops", "nbflip"};
  const auto path = dir / "particles_0012.h5";
  writeParticlesH5(path, info, p);
  {
    H5::H5File file(path.string(), H5F_ACC_RDONLY);
    EXPECT_EQ(scalarAttribute<std::uint64_t>(file, "count", H5::PredType::NATIVE_UINT64), 1000u);
    const H5::DataSet pos = file.openDataSet("/position");
    const H5::DataSet vel = file.openDataSet("/velocity");
    EXPECT_EQ(shapeOf(pos), (std::vector<hsize_t>{1000, 3}));
    EXPECT_EQ(shapeOf(vel), (std::vector<hsize_t>{1000, 3}));
    EXPECT_EQ(stringAttribute(vel, "units"), "m/s");
    std::vector<Vec3f> x(1000), v(1000);
    pos.read(x.data(), H5::PredType::NATIVE_FLOAT);
    vel.read(v.data(), H5::PredType::NATIVE_FLOAT);
    EXPECT_EQ(x, p.position);
    EXPECT_EQ(v, p.velocity);
    EXPECT_EQ(v[999], Vec3f(999.0f, -999.0f, 499.5f));
  }
  const auto emptyPath = dir / "particles_0000.h5";
  writeParticlesH5(emptyPath, info, Particles{});
  H5::H5File file(emptyPath.string(), H5F_ACC_RDONLY);
  EXPECT_EQ(shapeOf(file.openDataSet("/position")), (std::vector<hsize_t>{0, 3}));

  Particles broken = p;
  broken.velocity.pop_back();
  EXPECT_THROW(writeParticlesH5(dir / "bad.h5", info, broken), std::runtime_error);
}

TEST(FieldsH5, UnwritablePathIsAClearError) {
  testing::TempDir dir;
  const GridGeometry g = oddGrid();
  const CellField phi = makeCellField(g);
  const MacGrid vel(g);
  const NodeField solid = makeNodeField(g);
  const Particles particles;
  try {
    writeFieldsH5(dir / "missing" / "f.h5", FrameInfo{},
                  FrameData{phi, vel, phi, solid, particles, 0.15});
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot write fields file"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("missing/f.h5"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace nbflip
