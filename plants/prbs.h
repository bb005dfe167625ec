// Amplitude-modulated pseudo-random binary sequence (APRBS) for identification runs.
//
// Each input switches between "above" and "below" its center at random hold times of
// [min_hold, max_hold] samples; at every switch the distance from the center is drawn afresh,
// uniformly in [min_amplitude_fraction, 1] · amplitude, so the data cover the amplitude range
// (a plain PRBS only visits two levels, which cannot identify a nonlinear gain). The sequence
// respects the hard bounds and the per-sample rate limit: the target level is clamped to the
// bounds and the signal ramps towards it by at most du_max per sample. It starts at the
// center (clamped to the bounds).
//
// Deterministic for a given seed (std::mt19937_64; the distributions are this file's own, so
// the sequence is the same with every standard library).
//
// Thread-safety: none (Next() advances the generator).
#ifndef FMPC_PLANTS_PRBS_H_
#define FMPC_PLANTS_PRBS_H_

#include <Eigen/Core>
#include <cstdint>
#include <random>
#include <vector>

#include "absl/status/statusor.h"
#include "plants/plant.h"

namespace fmpc {

struct PrbsOptions {
  Eigen::VectorXd center;               // per input, input units
  Eigen::VectorXd amplitude;            // per input, > 0: the largest |u − center|
  double min_amplitude_fraction = 0.2;  // in [0, 1]
  int min_hold = 3;                     // samples, ≥ 1
  int max_hold = 15;                    // samples, ≥ min_hold
  uint64_t seed = 1;
  InputConstraints constraints;  // bounds and du_max per sample, all of size nu

  // INVALID_ARGUMENT naming the field: sizes, non-finite values, amplitude ≤ 0, holds, bounds.
  absl::Status Validate() const;
};

class AmplitudeModulatedPrbs {
 public:
  static absl::StatusOr<AmplitudeModulatedPrbs> Create(const PrbsOptions& options);

  // The next input vector (the first call returns the center).
  Eigen::VectorXd Next();
  // nu × n: the next n samples.
  Eigen::MatrixXd Generate(int n);

 private:
  explicit AmplitudeModulatedPrbs(const PrbsOptions& options);
  double Uniform01();

  PrbsOptions options_;
  std::mt19937_64 rng_;
  Eigen::VectorXd u_, target_;
  std::vector<int> hold_left_;
  std::vector<int> sign_;
  bool started_ = false;
};

}  // namespace fmpc

#endif  // FMPC_PLANTS_PRBS_H_
