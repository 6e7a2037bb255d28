// The plant's interaction schedule (vddo.plant): external torques over a time window and holds
// (joint spring-dampers about an anchor taken at the window's first tick). ClosedLoop's plant
// members (plant_dynamics.hpp) apply them with the friction.
#pragma once

#include "common.hpp"

namespace vddo_core {

struct External {
  double t0, t1;
  VectorXd tau;
};
struct Hold {
  double t0 = 0, t1 = 0, omega = 0;
  std::vector<int> sel;
  bool anchored = false;
  VectorXd qa;
  MatrixXd K, D;
};

}  // namespace vddo_core
