#include "plants/internal/methanol_water.h"

#include <algorithm>
#include <cmath>

namespace fmpc::internal {

double MethanolWater::Psat(int i, double t_kelvin) {
  return std::exp(kAntoineA[i] - kAntoineB[i] / (t_kelvin - 273.15 + kAntoineC[i]));
}

double MethanolWater::DlnPsatDt(int i, double t_kelvin) {
  const double s = t_kelvin - 273.15 + kAntoineC[i];
  return kAntoineB[i] / (s * s);
}

void MethanolWater::Activity(double x, double t_kelvin, double* gamma1, double* gamma2) {
  const double x1 = std::clamp(x, 0.0, 1.0);
  const double x2 = 1.0 - x1;
  const double rt = kRCal * t_kelvin;
  const double l12 = kV2 / kV1 * std::exp(-kA12 / rt);
  const double l21 = kV1 / kV2 * std::exp(-kA21 / rt);
  const double s1 = x1 + l12 * x2;
  const double s2 = x2 + l21 * x1;
  const double c = l12 / s1 - l21 / s2;
  *gamma1 = std::exp(-std::log(s1) + x2 * c);
  *gamma2 = std::exp(-std::log(s2) - x1 * c);
}

double MethanolWater::BubblePoint(double x, double p_kpa, double* y_eq) {
  const double x1 = std::clamp(x, 0.0, 1.0);
  // The bubble curve is concave in x: a square-root blend starts within a few kelvin.
  double t = kTb[1] - (kTb[1] - kTb[0]) * std::sqrt(x1);
  const double ln_p = std::log(p_kpa);
  double g1 = 1.0, g2 = 1.0, p1 = 0.0, p2 = 0.0;
  for (int it = 0; it < 30; ++it) {
    Activity(x1, t, &g1, &g2);
    p1 = x1 * g1 * Psat(0, t);
    p2 = (1.0 - x1) * g2 * Psat(1, t);
    const double sum = p1 + p2;
    const double dsum = p1 * DlnPsatDt(0, t) + p2 * DlnPsatDt(1, t);
    const double dt = -(std::log(sum) - ln_p) * sum / dsum;
    t += std::clamp(dt, -30.0, 30.0);
    if (std::abs(dt) < 1e-10) break;
  }
  if (y_eq != nullptr) {
    Activity(x1, t, &g1, &g2);
    *y_eq = x1 * g1 * Psat(0, t) / p_kpa;
  }
  return t;
}

double MethanolWater::HeatOfVaporization(int i, double t_kelvin) {
  const double r = std::max(kTc[i] - t_kelvin, 0.0) / (kTc[i] - kTb[i]);
  return kHvapAtTb[i] * std::pow(r, 0.38);
}

}  // namespace fmpc::internal
