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

}  // namespace assocvae::bind

#define ASSOCVAE_BIND(name, m)                                                     \
  static void assocvae_bind_##name(::pybind11::module_& m);                        \
  static ::assocvae::bind::Registrar assocvae_bind_reg_##name(#name,               \
                                                              &assocvae_bind_##name); \
  static void assocvae_bind_##name(::pybind11::module_& m)
