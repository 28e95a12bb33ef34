// PlanePipeline: every (stage, plane) pair runs once, after the previous stage on the three
// planes it reads and before the next stage there, for any plane count, stage count and chunk
// count, on one thread and on two.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <vector>

#include <tbb/task_arena.h>

#include "solver/grid/PlanePipeline.h"

namespace nbflip {
namespace {

/// Start and end tickets of every call, from one counter: call a ended before call b began iff
/// end(a) < start(b).
struct Log {
  int planes, stages;
  std::atomic<int> clock{0};
  std::vector<std::atomic<int>> start, end, calls;
  Log(int p, int s) : planes(p), stages(s), start(p * s), end(p * s), calls(p * s) {
    for (int i = 0; i < p * s; ++i) {
      start[i] = -1;
      end[i] = -1;
      calls[i] = 0;
    }
  }
  int at(int h, int k) const { return h * planes + k; }
};

void expectContract(int planes, int stages, int chunks, const std::uint32_t* cost = nullptr) {
  SCOPED_TRACE(::testing::Message() << planes << " planes, " << stages << " stages, up to "
                                    << chunks << " chunks" << (cost ? ", costs" : ""));
  Log log(planes, stages);
  PlanePipeline::run(
      planes, stages,
      [&](int h, int k) {
        ASSERT_GE(h, 0);
        ASSERT_LT(h, stages);
        ASSERT_GE(k, 0);
        ASSERT_LT(k, planes);
        const int i = log.at(h, k);
        log.start[i] = log.clock++;
        ++log.calls[i];
        log.end[i] = log.clock++;
      },
      cost, chunks);
  for (int h = 0; h < stages; ++h)
    for (int k = 0; k < planes; ++k) {
      const int i = log.at(h, k);
      ASSERT_EQ(log.calls[i].load(), 1) << "stage " << h << " plane " << k;
      for (int n = k - 1; n <= k + 1; ++n) {
        if (n < 0 || n >= planes) continue;
        if (h > 0) {
          EXPECT_LT(log.end[log.at(h - 1, n)], log.start[i])
              << "stage " << h << " on plane " << k << " before stage " << h - 1 << " on " << n;
        }
        if (h + 1 < stages) {
          EXPECT_LT(log.end[i], log.start[log.at(h + 1, n)])
              << "stage " << h + 1 << " on plane " << n << " before stage " << h << " on " << k;
        }
      }
    }
}

TEST(PlanePipeline, RunsEveryStageOnEveryPlaneOnceAndInDependencyOrder) {
  for (int stages : {1, 2, 3, 7})
    for (int planes : {1, 2, 5, 13, 14, 15, 29, 64, 67})
      for (int chunks : {1, 2, 3, 5})
        expectContract(planes, stages, chunks);
}

TEST(PlanePipeline, KeepsTheOrderOnTwoThreads) {
  tbb::task_arena arena(2);
  arena.execute([] {
    for (int stages : {2, 7})
      for (int planes : {28, 64, 131})
        for (int chunks : {2, 4})
          expectContract(planes, stages, chunks);
  });
}

/// A red-black toy with the pipeline's contract: stage h updates the cells of colour h % 2 on
/// plane k from the other colour on k - 1, k, k + 1. Pipelined, it must give the values of the
/// plain sequence of stages bit for bit.
TEST(PlanePipeline, RedBlackPassesGiveThePlainSequencesValues) {
  const int planes = 40, width = 6, stages = 7;
  auto update = [&](std::vector<double>& v, int h, int k) {
    for (int i = (k + h) % 2; i < width; i += 2) {
      double s = 0.3 * v[k * width + i] + 1.0 / (1 + i + k);
      for (int n : {k - 1, k + 1})
        if (n >= 0 && n < planes) s += 0.25 * v[n * width + i];
      if (i > 0) s += 0.125 * v[k * width + i - 1];
      if (i + 1 < width) s += 0.125 * v[k * width + i + 1];
      v[k * width + i] = s;
    }
  };
  std::vector<double> plain(planes * width);
  for (std::size_t i = 0; i < plain.size(); ++i)
    plain[i] = 0.01 * static_cast<double>(i % 17);
  std::vector<double> piped = plain;
  for (int h = 0; h < stages; ++h)
    for (int k = 0; k < planes; ++k)
      update(plain, h, k);
  tbb::task_arena arena(2);
  arena.execute([&] {
    PlanePipeline::run(
        planes, stages, [&](int h, int k) { update(piped, h, k); }, nullptr, 3);
  });
  EXPECT_EQ(plain, piped);
}

}  // namespace
}  // namespace nbflip
