#include <gtest/gtest.h>

#include <limits>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include <tbb/global_control.h>

#include <Eigen/SparseCholesky>

#include "PressureFixture.h"
#include "solver/pressure/PoissonSystem.h"

namespace nbflip::test {
namespace {

/// A liquid blob resting on the floor of a 16^3 tank (open top) around a solid sphere that
/// pierces it, with a random velocity: fractional faces, ghost-fluid rows and solid fluxes.
PressureScene blobWithSphere() {
  PressureScene s(Vec3i(16, 16, 16), 1.0 / 16, true);
  s.setLiquid([](const Vec3d& x) { return sphereSdf(x, Vec3d(0.5, 0.4, 0.5), 0.38); });
  s.setSolid([](const Vec3d& x) { return sphereSdf(x, Vec3d(0.58, 0.33, 0.47), 0.17); });
  s.randomVelocity(7);
  return s;
}

double relativeDifference(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return (a - b).norm() / b.norm();
}

TEST(PoissonSystem, SymmetricAndMatchesEigenProduct) {
  const PressureScene s = blobWithSphere();
  const PoissonSystem sys = assemblePoisson(s.velocity, s.input());
  ASSERT_GT(sys.size(), 800u);
  EXPECT_EQ(sys.floatingComponentCount, 0);
  const Eigen::SparseMatrix<double> a = sys.toEigen();
  const Eigen::SparseMatrix<double> at = a.transpose();
  EXPECT_EQ((a - at).norm(), 0.0);

  std::vector<double> x(sys.size()), y;
  for (std::size_t n = 0; n < x.size(); ++n)
    x[n] = std::sin(0.37 * n) + 0.1;
  sys.multiply(x, y);
  const Eigen::VectorXd ye = a * Eigen::Map<const Eigen::VectorXd>(x.data(), x.size());
  EXPECT_LT(relativeDifference(Eigen::Map<const Eigen::VectorXd>(y.data(), y.size()), ye), 1e-14);

  // Diagonal dominance: every row sum is >= 0, and > 0 exactly on ghost-fluid rows.
  const Eigen::VectorXd rowSums = a * Eigen::VectorXd::Ones(sys.size());
  EXPECT_GE(rowSums.minCoeff(), -1e-9 * sys.diag[0]);
  EXPECT_GT(rowSums.maxCoeff(), 0.0);
}

TEST(PoissonSystem, PcgMatchesEigenDirectSolve) {
  PressureScene s = blobWithSphere();
  const PoissonSystem sys = assemblePoisson(s.velocity, s.input());
  const Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(sys.toEigen());
  ASSERT_EQ(ldlt.info(), Eigen::Success);
  const Eigen::VectorXd exact =
      ldlt.solve(Eigen::Map<const Eigen::VectorXd>(sys.rhs.data(), sys.rhs.size()));

  PressureSettings settings;
  settings.tolerance = 1e-10;
  std::map<Preconditioner, int> iterations;
  for (const Preconditioner pc :
       {Preconditioner::Mic0, Preconditioner::None, Preconditioner::Multigrid}) {
    settings.preconditioner = pc;
    std::vector<double> x(sys.size(), 0.0);
    const PcgResult r = solvePcg(sys, x, settings);
    EXPECT_TRUE(r.converged) << preconditionerName(pc);
    EXPECT_LE(r.residual, 2e-10) << preconditionerName(pc);
    EXPECT_LT(relativeDifference(Eigen::Map<const Eigen::VectorXd>(x.data(), x.size()), exact),
              1e-6)
        << preconditionerName(pc);
    iterations[pc] = r.iterations;
  }
  // Each preconditioner must pay for itself: MIC(0) markedly fewer iterations than plain CG,
  // multigrid fewer than MIC(0).
  const int mic = iterations[Preconditioner::Mic0], none = iterations[Preconditioner::None];
  const int mg = iterations[Preconditioner::Multigrid];
  EXPECT_LT(mic * 2, none) << mic << " vs " << none;
  EXPECT_LT(mg, mic) << mg << " vs " << mic;
}

TEST(PoissonSystem, PcgIsIndependentOfTheStartVector) {
  const PressureScene s = blobWithSphere();
  const PoissonSystem sys = assemblePoisson(s.velocity, s.input());
  PressureSettings settings;
  settings.tolerance = 1e-10;
  std::vector<double> x0(sys.size(), 0.0), x1(sys.size(), 250.0);
  EXPECT_TRUE(solvePcg(sys, x0, settings).converged);
  EXPECT_TRUE(solvePcg(sys, x1, settings).converged);
  const Eigen::Map<const Eigen::VectorXd> a(x0.data(), x0.size()), b(x1.data(), x1.size());
  EXPECT_LT(relativeDifference(a, b), 1e-7);
}

TEST(PoissonSystem, PcgResultDoesNotDependOnThreadCount) {
  // 24^3 with liquid below y = 0.8: ~11000 rows, several reduction leaves of 4096.
  PressureScene s(Vec3i(24, 24, 24), 1.0 / 24, true);
  s.setLiquid([](const Vec3d& x) { return x.y() - 0.8; });
  s.setSolid([](const Vec3d& x) { return sphereSdf(x, Vec3d(0.4, 0.3, 0.6), 0.2); });
  s.randomVelocity(21);
  const PoissonSystem sys = assemblePoisson(s.velocity, s.input());
  ASSERT_GT(sys.size(), 2u * 4096u);
  PressureSettings settings;
  settings.tolerance = 1e-9;
  const auto solveWith = [&](int threads) {
    const tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    std::vector<double> x(sys.size(), 0.0);
    const PcgResult r = solvePcg(sys, x, settings);
    return std::pair{r, x};
  };
  const auto [r1, x1] = solveWith(1);
  const auto [r4, x4] = solveWith(4);
  EXPECT_EQ(r1.iterations, r4.iterations);
  EXPECT_EQ(r1.residual, r4.residual);
  EXPECT_EQ(x1, x4);  // bit for bit: the reductions split the same way on any thread count
}

TEST(PoissonSystem, RejectsBadInput) {
  PressureScene s(Vec3i(4, 4, 4), 0.25, true);
  s.setLiquid([](const Vec3d& x) { return x.y() - 0.5; });
  s.dt = 0.0;
  EXPECT_THROW(assemblePoisson(s.velocity, s.input()), std::runtime_error);
  s.dt = 0.01;
  MacGrid wrong(GridGeometry{Vec3i(4, 5, 4), 0.25, Vec3d::Zero()});
  EXPECT_THROW(assemblePoisson(wrong, s.input()), std::runtime_error);

  s.open[0](2, 1, 1) = 1.5f;
  EXPECT_THROW(assemblePoisson(s.velocity, s.input()), std::runtime_error);
  s.open[0](2, 1, 1) = 1.0f;

  s.velocity.v()(1, 1, 1) = std::numeric_limits<float>::quiet_NaN();
  const PoissonSystem nan = assemblePoisson(s.velocity, s.input());
  std::vector<double> x(nan.size(), 0.0);
  EXPECT_THROW(solvePcg(nan, x, s.settings), std::runtime_error);
  s.velocity.v()(1, 1, 1) = 0.0f;

  const PoissonSystem sys = assemblePoisson(s.velocity, s.input());
  x.assign(sys.size() + 1, 0.0);
  EXPECT_THROW(solvePcg(sys, x, s.settings), std::runtime_error);
}

TEST(PoissonSystem, AnOpenFractionOutsideZeroToOneIsNamedWhereverItIs) {
  // 48^3: each face array spans several of the check's chunks. One bad value at a time, on each
  // axis, at the first, a middle and the last face: the error names the axis, the value and the
  // sample, and a clean array passes.
  PressureScene s(Vec3i(48, 48, 48), 1.0 / 48, true);
  s.setLiquid([](const Vec3d& x) { return x.y() - 0.5; });
  EXPECT_NO_THROW(assemblePoisson(s.velocity, s.input()));
  for (int a = 0; a < 3; ++a) {
    std::vector<float>& w = s.open[a].array().values();
    for (const std::size_t at : {std::size_t{0}, w.size() / 2 + 7, w.size() - 1})
      for (const float bad : {1.5f, -0.25f, std::numeric_limits<float>::quiet_NaN()}) {
        const float kept = w[at];
        w[at] = bad;
        std::string message;
        try {
          assemblePoisson(s.velocity, s.input());
        } catch (const std::runtime_error& e) {
          message = e.what();
        }
        w[at] = kept;
        const std::string want = std::string("faceOpen.") + "uvw"[a] + " has " +
                                 std::to_string(bad) + " at sample " + std::to_string(at) +
                                 ", outside [0, 1]";
        EXPECT_NE(message.find(want), std::string::npos) << "got: " << message;
      }
  }
}

}  // namespace
}  // namespace nbflip::test
