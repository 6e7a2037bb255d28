// What every part of the core shares: the Pinocchio, Eigen and standard headers, the namespace
// aliases and matrix types. The core's parts live in namespace vddo_core (hidden visibility:
// nothing but the Python module is exported from the .so). No Python here: the controllers'
// headers are also the C++ library's (include/vddo/controller.hpp); the bindings' own headers
// add pybind11 through py_common.hpp. Bad input throws std::invalid_argument (pybind11 raises
// it as ValueError).
#pragma once

#include <pinocchio/multibody.hpp>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <Eigen/SVD>

#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

namespace pin = pinocchio;

using Eigen::Dynamic;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using RowMat = Eigen::Matrix<double, Dynamic, Dynamic, Eigen::RowMajor>;
using RowMap = Eigen::Map<RowMat>;
using VecMap = Eigen::Map<VectorXd>;
using Matrix6x = pin::Data::Matrix6x;
// a model shared by the parts that read it (the Python object's, kept alive, or the library's)
using ModelPtr = std::shared_ptr<const pin::Model>;

namespace vddo_core {
inline const ModelPtr &need_model(const ModelPtr &m) {
  if (!m) throw std::invalid_argument("a spec without its model");
  return m;
}
}  // namespace vddo_core
