// Each capability binds itself into a submodule of assocvae._core:
//
//   ASSOCVAE_BIND(robot, m) { m.def(...); }   // in bind_robot.cpp
//
// module.cpp creates the submodule `_core.<name>` and calls every registered
// function in name order. Helpers for checking numpy arguments live here too.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <functional>
#include <map>
#include <string>
#include <utility>

#include "common/error.hpp"

namespace assocvae::bind {

namespace py = pybind11;

using BindFn = void (*)(py::module_&);

inline std::map<std::string, BindFn>& registry() {
  static std::map<std::string, BindFn> fns;
  return fns;
}

struct Registrar {
  Registrar(const char* name, BindFn fn) { registry()[name] = fn; }
};

/// C-contiguous array of T (converting if needed) with the number of
/// dimensions checked; `name` is used in the error message.
template <typename T>
using CArray = py::array_t<T, py::array::c_style | py::array::forcecast>;

template <typename T>
void check_ndim(const CArray<T>& a, int ndim, const char* name) {
  if (a.ndim() != ndim)
    throw py::value_error(std::string(name) + ": expected a " + std::to_string(ndim) +
                          "-D array, got " + std::to_string(a.ndim()) + "-D");
}

template <typename T>
void check_dim(const CArray<T>& a, int axis, py::ssize_t size, const char* name) {
  if (a.shape(axis) != size)
    throw py::value_error(std::string(name) + ": expected size " + std::to_string(size) +
                          " on axis " + std::to_string(axis) + ", got " +
                          std::to_string(a.shape(axis)));
}

/// A settings struct built from keyword arguments: the engine's defaults for
/// the fields not given, each given one set through its bound (read/write)
/// property, then T::validate(). The bound class is the one definition of
/// the names and defaults: the Python layer passes only what it was given.
/// An unknown name or a value the field cannot hold raises TypeError
/// naming the field.
template <typename T>
T from_kwargs(const py::kwargs& kwargs) {
  py::object o = py::cast(T());
  for (const auto& item : kwargs) {
    const std::string key = py::str(item.first);
    if (key.rfind("_", 0) == 0 || !py::hasattr(o, key.c_str()) ||
        py::hasattr(py::getattr(o, key.c_str()), "__call__"))
      throw py::type_error(std::string(py::str(o.attr("__class__").attr("__name__"))) +
                           ": unknown setting '" + key + "'");
    try {
      py::setattr(o, key.c_str(), item.second);
    } catch (py::error_already_set& e) {
      if (!e.matches(PyExc_TypeError)) throw;
      throw py::type_error(key + ": cannot be stored in the engine's setting (got " +
                           std::string(py::repr(item.second)) + ")");
    }
  }
  T r = o.cast<T>();
  r.validate();
  return r;
}

/// The docstring of a bound settings class: what it holds and the header that
/// defines it, then what every settings class offers.
inline std::string settings_doc(const std::string& what, const std::string& header) {
  return what + " (" + header +
         "): the engine's defaults, read/write fields, validate() raises ValueError naming the "
         "first bad setting.";
}

/// Bind the keyword constructor, validate() and a field-listing __repr__ of
/// a settings class whose fields `names` are already bound.
template <typename T>
void settings_class(py::class_<T>& c) {
  c.def(py::init(&from_kwargs<T>), "Engine defaults, with the given fields set; validated.")
      .def("validate", &T::validate, "Raise ValueError naming the first bad setting.")
      .def("__repr__", [](const py::object& self) {
        std::string out = std::string(py::str(self.attr("__class__").attr("__name__"))) + "(";
        bool first = true;
        for (const auto& name : py::module_::import("builtins").attr("dir")(self)) {
          const std::string k = py::str(name);
          if (k.rfind("_", 0) == 0) continue;
          py::object v = py::getattr(self, name);
          if (py::hasattr(v, "__call__")) continue;
          out += (first ? "" : ", ") + k + "=" + std::string(py::repr(v));
          first = false;
        }
        return out + ")";
      });
}

}  // namespace assocvae::bind

#define ASSOCVAE_BIND(name, m)                                                               \
  static void assocvae_bind_##name(::pybind11::module_& m);                                  \
  static ::assocvae::bind::Registrar assocvae_bind_reg_##name(#name, &assocvae_bind_##name); \
  static void assocvae_bind_##name(::pybind11::module_& m)
