// Pinocchio objects of the Python side taken by reference: pinocchio.Model / pinocchio.Data are
// boost::python wrappers, so a pybind11 handle is re-wrapped as a boost::python object to extract
// the C++ object it holds (the Python side and the core then share one Model and one Data).
#pragma once

#include <boost/python.hpp>

#include "common.hpp"

namespace bp = boost::python;

namespace vddo_core {

template <class T>
T &from_python(const py::object &o, const char *what) {
  bp::object b(bp::handle<>(bp::borrowed(o.ptr())));
  bp::extract<T &> ex(b);
  if (!ex.check()) throw py::type_error(std::string("expected a ") + what);
  return ex();
}

}  // namespace vddo_core
