#include "plants/internal/tagged_plant.h"

namespace fmpc::internal {

Eigen::VectorXd DescribedPlant::nominal_input() const { return description_.nominal_input; }

Eigen::VectorXd DescribedPlant::nominal_disturbance() const {
  return description_.nominal_disturbance;
}

InputConstraints DescribedPlant::input_constraints() const {
  return description_.input_constraints;
}

}  // namespace fmpc::internal
