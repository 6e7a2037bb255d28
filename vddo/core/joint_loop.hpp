// The closed loop and a controller alone for the per-joint controller (joint_controller.hpp):
// not inline, compiled in bindings.cpp's translation unit, since it shares no code with the task
// controllers compiled in loop.cpp and the two compilers then take about as long (setup.py,
// docs/architecture.md).
#pragma once

#include "joint_controller.hpp"
#include "loop.hpp"

namespace vddo_core {

ClosedLoop::ClosedLoop(const JointControllerSpec &c, const PlantSpec &p, double dt, int substeps,
                       int check_every, bool stop, bool vector_space)
    : plant_(p.model, vector_space, &p),
      ctrl_(std::make_unique<JointPhaseController>(c)),
      dt_(dt),
      substeps_(substeps),
      check_every_(check_every),
      stop_(stop) {
  check(dt, substeps, check_every);
}

std::unique_ptr<Controller> make_controller(const JointControllerSpec &s) {
  return std::make_unique<JointPhaseController>(s);
}

}  // namespace vddo_core
