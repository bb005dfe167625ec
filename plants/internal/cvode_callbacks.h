// The CVODES callbacks every plant integrator registers: one definition of the translation from
// a PlantModel's Status to CVODES' return convention (STYLE.md: nothing throws across the C
// boundary; the reason is kept for the caller).
#ifndef FMPC_PLANTS_INTERNAL_CVODE_CALLBACKS_H_
#define FMPC_PLANTS_INTERNAL_CVODE_CALLBACKS_H_

#include <cvodes/cvodes.h>
#include <nvector/nvector_serial.h>

#include <string>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "plants/plant.h"

namespace fmpc::internal {

// What the callbacks see (user_data). `u` points at the inputs held over the current sample;
// for difference-quotient sensitivities it is CVODES' parameter array, whose first nu entries
// are the held input. Not owned; must outlive the integration.
struct CvodeCallbackData {
  const PlantModel* model = nullptr;
  const double* u = nullptr;
  const double* d = nullptr;
  absl::Status model_error;    // the model's last non-OK reason
  std::string solver_message;  // CVODES' last error message
};

// CVRhsFn: 0 on success, +1 (recoverable) when the model says OUT_OF_RANGE, −1 otherwise.
inline int CvodeRhsTrampoline(sunrealtype /*t*/, N_Vector x, N_Vector xdot,
                              void* user_data) noexcept {
  auto* data = static_cast<CvodeCallbackData*>(user_data);
  absl::Status s =
      data->model->Rhs(N_VGetArrayPointer(x), data->u, data->d, N_VGetArrayPointer(xdot));
  if (s.ok()) return 0;
  const bool recoverable = absl::IsOutOfRange(s);
  data->model_error = std::move(s);
  return recoverable ? 1 : -1;
}

// CVErrHandlerFn: keeps CVODES' message for the Status the integrator returns.
inline void CvodeErrorTrampoline(int /*code*/, const char* module, const char* function, char* msg,
                                 void* user_data) noexcept {
  auto* data = static_cast<CvodeCallbackData*>(user_data);
  data->solver_message = absl::StrCat(module, "/", function, ": ", msg);
}

}  // namespace fmpc::internal

#endif  // FMPC_PLANTS_INTERNAL_CVODE_CALLBACKS_H_
