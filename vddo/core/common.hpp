// What every part of the core shares: the Pinocchio, Eigen, pybind11 and standard headers, the
// namespace aliases and matrix types. The core's parts live in namespace vddo_core (hidden
// visibility: nothing but the Python module is exported from the .so).
#pragma once

#include <pinocchio/multibody.hpp>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <Eigen/SVD>

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

namespace py = pybind11;
namespace pin = pinocchio;

using Eigen::Dynamic;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using RowMat = Eigen::Matrix<double, Dynamic, Dynamic, Eigen::RowMajor>;
using RowMap = Eigen::Map<RowMat>;
using VecMap = Eigen::Map<VectorXd>;
using Matrix6x = pin::Data::Matrix6x;
