// A nonlinear first-order plant driven by a random staircase, in engineering units, for the suites
// that turn historian-like samples into a model: y in K (about 400–440), u in % (0–100).
#ifndef FMPC_TESTING_STAIRCASE_PLANT_H_
#define FMPC_TESTING_STAIRCASE_PLANT_H_

#include <cmath>
#include <random>
#include <vector>

namespace fmpc::testing {

// One sample period: y relaxes a quarter of the way to its static curve at u.
inline double StaircasePlantNext(double y, double u) {
  const double target = 400.0 + 40.0 * (1.0 - std::exp(-u / 40.0));
  return y + 0.25 * (target - y);
}

struct StaircaseRun {
  std::vector<double> y, u;  // one entry per sample period; u is held over [t_k, t_{k+1})
};

// `rows` periods from y = 410 K, u = 30 %; u jumps to a uniform level every 1–6 periods, drawn
// from `rng` (left advanced, so a caller may go on drawing from it).
inline StaircaseRun RunStaircasePlant(int rows, std::mt19937* rng) {
  std::uniform_real_distribution<double> level(0.0, 100.0);
  std::uniform_int_distribution<int> hold(1, 6);
  StaircaseRun run;
  double y = 410.0, u = 30.0;
  int left = 0;
  for (int k = 0; k < rows; ++k) {
    if (left-- <= 0) {
      u = level(*rng);
      left = hold(*rng);
    }
    run.y.push_back(y);
    run.u.push_back(u);
    y = StaircasePlantNext(y, u);
  }
  return run;
}

}  // namespace fmpc::testing

#endif  // FMPC_TESTING_STAIRCASE_PLANT_H_
