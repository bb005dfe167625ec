// Named access to a model's parameter struct: one {name, pointer-to-member} row per constant,
// so that parameter_names()/parameter()/SetParameter() are written once for every model.
#ifndef FMPC_PLANTS_INTERNAL_PARAMETER_TABLE_H_
#define FMPC_PLANTS_INTERNAL_PARAMETER_TABLE_H_

#include <cmath>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"

namespace fmpc::internal {

template <typename Params>
class ParameterTable {
 public:
  struct Row {
    std::string_view name;
    double Params::*member;
    bool positive;  // must stay > 0
  };
  explicit ParameterTable(std::vector<Row> rows) : rows_(std::move(rows)) {}

  std::vector<std::string> Names() const {
    std::vector<std::string> names;
    for (const Row& r : rows_) names.emplace_back(r.name);
    return names;
  }
  absl::StatusOr<double> Get(const Params& p, std::string_view name) const {
    for (const Row& r : rows_) {
      if (r.name == name) return p.*(r.member);
    }
    return absl::NotFoundError(absl::StrCat("parameter: unknown name \"", std::string(name), "\""));
  }
  absl::Status Set(Params& p, std::string_view name, double value) const {
    for (const Row& r : rows_) {
      if (r.name != name) continue;
      if (!std::isfinite(value) || (r.positive && !(value > 0.0))) {
        return absl::InvalidArgumentError(absl::StrCat(
            std::string(name), ": must be finite", r.positive ? " and > 0" : "", ", got ", value));
      }
      p.*(r.member) = value;
      return absl::OkStatus();
    }
    return absl::NotFoundError(absl::StrCat("parameter: unknown name \"", std::string(name), "\""));
  }

 private:
  std::vector<Row> rows_;
};

}  // namespace fmpc::internal

#endif  // FMPC_PLANTS_INTERNAL_PARAMETER_TABLE_H_
