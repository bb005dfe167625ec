#include "plants/sundials_handles.h"

#include <sunlinsol/sunlinsol_band.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_band.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "absl/status/status.h"

namespace fmpc {

namespace {

absl::Status NullHandle(const char* what) {
  return absl::InternalError(std::string("SUNDIALS returned a null ") + what);
}

}  // namespace

absl::StatusOr<SunContext> SunContext::Create() {
  SUNContext ctx = nullptr;
  if (SUNContext_Create(nullptr, &ctx) != 0 || ctx == nullptr) return NullHandle("SUNContext");
  return SunContext(ctx);
}

absl::StatusOr<NVector> NVector::Serial(sunindextype length, SUNContext ctx) {
  N_Vector v = N_VNew_Serial(length, ctx);
  if (v == nullptr) return NullHandle("N_Vector");
  return NVector(v);
}

absl::StatusOr<SunMatrix> SunMatrix::Dense(sunindextype n, SUNContext ctx) {
  SUNMatrix m = SUNDenseMatrix(n, n, ctx);
  if (m == nullptr) return NullHandle("dense SUNMatrix");
  return SunMatrix(m);
}

absl::StatusOr<SunMatrix> SunMatrix::Band(sunindextype n, sunindextype upper, sunindextype lower,
                                          SUNContext ctx) {
  // SUNBandMatrix already stores upper + lower superdiagonals for the LU fill-in.
  SUNMatrix m = SUNBandMatrix(n, upper, lower, ctx);
  if (m == nullptr) return NullHandle("band SUNMatrix");
  return SunMatrix(m);
}

absl::StatusOr<SunLinearSolver> SunLinearSolver::Dense(N_Vector y, SUNMatrix a, SUNContext ctx) {
  SUNLinearSolver s = SUNLinSol_Dense(y, a, ctx);
  if (s == nullptr) return NullHandle("dense SUNLinearSolver");
  return SunLinearSolver(s);
}

absl::StatusOr<SunLinearSolver> SunLinearSolver::Band(N_Vector y, SUNMatrix a, SUNContext ctx) {
  SUNLinearSolver s = SUNLinSol_Band(y, a, ctx);
  if (s == nullptr) return NullHandle("band SUNLinearSolver");
  return SunLinearSolver(s);
}

absl::StatusOr<CvodeMemory> CvodeMemory::Bdf(SUNContext ctx) {
  void* mem = CVodeCreate(CV_BDF, ctx);
  if (mem == nullptr) return NullHandle("CVODES memory");
  return CvodeMemory(mem);
}

}  // namespace fmpc
