// RAII owners of the SUNDIALS 6.4 C handles: SUNContext, N_Vector (serial), SUNMatrix (dense or
// band), SUNLinearSolver (dense or band) and the CVODES memory block. Each owns exactly one
// handle, frees it in the destructor, is movable and not copyable. Creation returns INTERNAL
// when SUNDIALS returns a null handle.
//
// Destruction order matters to SUNDIALS only in that everything created with a context must be
// freed before the context: declare the SunContext first (members are destroyed in reverse).
//
// Thread-safety: none; a handle belongs to one thread at a time.
#ifndef FMPC_PLANTS_SUNDIALS_HANDLES_H_
#define FMPC_PLANTS_SUNDIALS_HANDLES_H_

#include <cvodes/cvodes.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sundials/sundials_linearsolver.h>
#include <sundials/sundials_matrix.h>

#include <utility>

#include "absl/status/statusor.h"

namespace fmpc {

namespace internal {

// Owns one pointer-like handle `T`, released by `Free(T)`.
template <typename T, void (*Free)(T)>
class SunHandle {
 public:
  SunHandle() = default;
  explicit SunHandle(T h) : h_(h) {}
  ~SunHandle() { Reset(); }
  SunHandle(const SunHandle&) = delete;
  SunHandle& operator=(const SunHandle&) = delete;
  SunHandle(SunHandle&& o) noexcept : h_(std::exchange(o.h_, nullptr)) {}
  SunHandle& operator=(SunHandle&& o) noexcept {
    if (this != &o) {
      Reset();
      h_ = std::exchange(o.h_, nullptr);
    }
    return *this;
  }
  T get() const { return h_; }
  explicit operator bool() const { return h_ != nullptr; }
  void Reset() {
    if (h_ != nullptr) Free(std::exchange(h_, nullptr));
  }

 private:
  T h_ = nullptr;
};

inline void FreeContext(SUNContext c) { SUNContext_Free(&c); }
inline void FreeVector(N_Vector v) { N_VDestroy(v); }
inline void FreeMatrix(SUNMatrix m) { SUNMatDestroy(m); }
inline void FreeLinearSolver(SUNLinearSolver s) { SUNLinSolFree(s); }
inline void FreeCvode(void* mem) { CVodeFree(&mem); }

}  // namespace internal

class SunContext : public internal::SunHandle<SUNContext, internal::FreeContext> {
 public:
  using SunHandle::SunHandle;
  static absl::StatusOr<SunContext> Create();
};

class NVector : public internal::SunHandle<N_Vector, internal::FreeVector> {
 public:
  using SunHandle::SunHandle;
  static absl::StatusOr<NVector> Serial(sunindextype length, SUNContext ctx);
  double* data() const { return N_VGetArrayPointer(get()); }
  sunindextype size() const { return N_VGetLength(get()); }
};

class SunMatrix : public internal::SunHandle<SUNMatrix, internal::FreeMatrix> {
 public:
  using SunHandle::SunHandle;
  static absl::StatusOr<SunMatrix> Dense(sunindextype n, SUNContext ctx);
  // Storage upper bandwidth is `upper + lower` so that the band LU has room for fill-in.
  static absl::StatusOr<SunMatrix> Band(sunindextype n, sunindextype upper, sunindextype lower,
                                        SUNContext ctx);
};

class SunLinearSolver : public internal::SunHandle<SUNLinearSolver, internal::FreeLinearSolver> {
 public:
  using SunHandle::SunHandle;
  static absl::StatusOr<SunLinearSolver> Dense(N_Vector y, SUNMatrix a, SUNContext ctx);
  static absl::StatusOr<SunLinearSolver> Band(N_Vector y, SUNMatrix a, SUNContext ctx);
};

class CvodeMemory : public internal::SunHandle<void*, internal::FreeCvode> {
 public:
  using SunHandle::SunHandle;
  // BDF (CV_BDF) with the default Newton nonlinear solver.
  static absl::StatusOr<CvodeMemory> Bdf(SUNContext ctx);
};

}  // namespace fmpc

#endif  // FMPC_PLANTS_SUNDIALS_HANDLES_H_
