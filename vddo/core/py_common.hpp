// The bindings' headers: pybind11 on top of what every part shares (common.hpp). Included by the
// parts that take or return Python objects (the bindings, the loop's arrays, the task kernel).
#pragma once

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "common.hpp"

namespace py = pybind11;
