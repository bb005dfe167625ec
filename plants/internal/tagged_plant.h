// What every simulated plant of the registry shares: its fixed description (DescribedPlant: name,
// time unit, tags, operating point, input limits, sample period), its parameter struct with a table
// of named constants (parameter_table.h), and Clone as a copy. A plant derives from
// TaggedPlant<ItsModel, ItsParams>, passes its PlantDescription to the constructor, writes the
// model itself (Rhs, Outputs, InitialGuess) and defines a static Parameters() table.
#ifndef FMPC_PLANTS_INTERNAL_TAGGED_PLANT_H_
#define FMPC_PLANTS_INTERNAL_TAGGED_PLANT_H_

#include <Eigen/Core>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "plants/internal/parameter_table.h"
#include "plants/plant.h"

namespace fmpc::internal {

// The facts of a plant that do not depend on its parameters: what PlantModel reports beside the
// physics. `name` and `time_unit` must outlive the plant (string literals).
struct PlantDescription {
  std::string_view name;
  std::string_view time_unit;
  std::vector<Tag> states, inputs, outputs, disturbances;
  // The paper's operating point.
  Eigen::VectorXd nominal_input, nominal_disturbance;
  InputConstraints input_constraints;
  double default_sample_period = 0.0;  // in time_unit
};

// The PlantModel accessors that report a PlantDescription.
class DescribedPlant : public PlantModel {
 public:
  std::string_view name() const final { return description_.name; }
  std::string_view time_unit() const final { return description_.time_unit; }
  const std::vector<Tag>& states() const final { return description_.states; }
  const std::vector<Tag>& inputs() const final { return description_.inputs; }
  const std::vector<Tag>& outputs() const final { return description_.outputs; }
  const std::vector<Tag>& disturbances() const final { return description_.disturbances; }
  // Copies, defined in tagged_plant.cc: inlined into a caller that knows the plant's type and
  // indexes the result, they make GCC's -Wnull-dereference warn about copying a vector that
  // might be empty.
  Eigen::VectorXd nominal_input() const final;
  Eigen::VectorXd nominal_disturbance() const final;
  InputConstraints input_constraints() const final;
  double default_sample_period() const final { return description_.default_sample_period; }

 protected:
  explicit DescribedPlant(PlantDescription description) : description_(std::move(description)) {}

 private:
  PlantDescription description_;
};

template <typename Derived, typename Params>
class TaggedPlant : public DescribedPlant {
 public:
  std::vector<std::string> parameter_names() const final { return Derived::Parameters().Names(); }
  absl::StatusOr<double> parameter(std::string_view name) const final {
    return Derived::Parameters().Get(params_, name);
  }
  absl::Status SetParameter(std::string_view name, double value) final {
    return Derived::Parameters().Set(params_, name, value);
  }
  std::unique_ptr<PlantModel> Clone() const final {
    return std::make_unique<Derived>(static_cast<const Derived&>(*this));
  }

  const Params& params() const { return params_; }

 protected:
  TaggedPlant(const Params& params, PlantDescription description)
      : DescribedPlant(std::move(description)), params_(params) {}

  Params params_;
};

}  // namespace fmpc::internal

#endif  // FMPC_PLANTS_INTERNAL_TAGGED_PLANT_H_
