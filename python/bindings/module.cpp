// assocvae._core: the private compiled module. Every capability registers a
// submodule through ASSOCVAE_BIND (see registry.hpp).
#include "common/parallel.hpp"
#include "registry.hpp"

#ifndef ASSOCVAE_VERSION
#define ASSOCVAE_VERSION "dev"
#endif

namespace py = pybind11;

PYBIND11_MODULE(_core, m) {
  m.doc() = "assocvae's compiled engine (private: use the assocvae package)";
  m.attr("__version__") = ASSOCVAE_VERSION;

  static py::exception<assocvae::Error> engine_error(m, "EngineError", PyExc_RuntimeError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const assocvae::InvalidArgument& e) {
      PyErr_SetString(PyExc_ValueError, e.message().c_str());
    } catch (const assocvae::Error& e) {
      py::set_error(engine_error, e.what());
    }
  });

  m.def(
      "hardware_threads", [] { return assocvae::resolve_threads(0); },
      "Number of hardware threads the engine uses when threads=0.");

  for (const auto& [name, fn] : assocvae::bind::registry()) {
    py::module_ sub = m.def_submodule(name.c_str());
    fn(sub);
  }
}
