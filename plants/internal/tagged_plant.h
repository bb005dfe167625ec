// What every simulated plant of the registry shares: its tag lists, its parameter struct with
// a table of named constants (parameter_table.h), and Clone as a copy. A plant derives from
// TaggedPlant<ItsModel, ItsParams>, passes its tags to the constructor, writes the model itself
// (Rhs, Outputs, operating point, constraints) and defines a static Parameters() table.
#ifndef FMPC_PLANTS_INTERNAL_TAGGED_PLANT_H_
#define FMPC_PLANTS_INTERNAL_TAGGED_PLANT_H_

#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "plants/internal/parameter_table.h"
#include "plants/plant.h"

namespace fmpc::internal {

template <typename Derived, typename Params>
class TaggedPlant : public PlantModel {
 public:
  const std::vector<Tag>& states() const final { return states_; }
  const std::vector<Tag>& inputs() const final { return inputs_; }
  const std::vector<Tag>& outputs() const final { return outputs_; }
  const std::vector<Tag>& disturbances() const final { return disturbances_; }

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
  TaggedPlant(const Params& params, std::vector<Tag> states, std::vector<Tag> inputs,
              std::vector<Tag> outputs, std::vector<Tag> disturbances)
      : params_(params),
        states_(std::move(states)),
        inputs_(std::move(inputs)),
        outputs_(std::move(outputs)),
        disturbances_(std::move(disturbances)) {}

  Params params_;

 private:
  std::vector<Tag> states_, inputs_, outputs_, disturbances_;
};

}  // namespace fmpc::internal

#endif  // FMPC_PLANTS_INTERNAL_TAGGED_PLANT_H_
