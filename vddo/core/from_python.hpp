// Pinocchio objects of the Python side taken by reference: pinocchio.Model / pinocchio.Data are
// boost::python wrappers, so a pybind11 handle is re-wrapped as a boost::python object to extract
// the C++ object it holds (the Python side and the core then share one Model and one Data).
#pragma once

#include <boost/python.hpp>

#include "py_common.hpp"

namespace bp = boost::python;

namespace vddo_core {

template <class T>
T &from_python(const py::object &o, const char *what) {
  bp::object b(bp::handle<>(bp::borrowed(o.ptr())));
  bp::extract<T &> ex(b);
  if (!ex.check()) throw py::type_error(std::string("expected a ") + what);
  return ex();
}

// keeps the Python object that owns a model alive as long as the core shares the model; the
// last owner may let go without the GIL (a controller destroyed on another thread)
struct PyOwner {
  py::object owner;
  void operator()(const pin::Model *) {
    py::gil_scoped_acquire gil;
    owner = py::object();
  }
};

// a pinocchio.Model of the Python side as the core shares it (no copy)
inline ModelPtr model_ptr(const py::object &o) {
  const pin::Model &m = from_python<pin::Model>(o, "pinocchio.Model");
  return ModelPtr(&m, PyOwner{o});
}

// the Python object a shared model came from (None for one the core made)
inline py::object model_object(const ModelPtr &m) {
  if (const PyOwner *d = std::get_deleter<PyOwner>(m)) return d->owner;
  return py::none();
}

// a spec's `model` field as a Python property: a pinocchio.Model in, the same object out
template <class T>
py::class_<T> model_property(py::class_<T> c, ModelPtr T::*field) {
  c.def_property(
      "model", [field](const T &s) { return model_object(s.*field); },
      [field](T &s, const py::object &o) { s.*field = model_ptr(o); });
  return c;
}

}  // namespace vddo_core
