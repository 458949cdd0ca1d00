// assocvae._core: the private compiled module. Every capability registers a
// submodule through ASSOCVAE_BIND (see registry.hpp).
#include "common/cpu.hpp"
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
  m.def(
      "simd_level",
      [] { return std::string(assocvae::simd_level_name(assocvae::cpu_simd_level())); },
      "Vector instruction set the engine's kernels use: 'avx512', 'avx2' or 'generic' (the CPU's "
      "best, capped by the ASSOCVAE_ISA environment variable at the first call).");
  m.def(
      "hardware_simd_level",
      [] { return std::string(assocvae::simd_level_name(assocvae::cpu_hardware_level())); },
      "The best vector instruction set this CPU has, ignoring ASSOCVAE_ISA.");

  // The submodules whose classes other submodules take as arguments come first, so that every
  // signature names them (the committed stubs, python/assocvae/_core/*.pyi, come from these).
  const auto& reg = assocvae::bind::registry();
  const std::string first[] = {"robot", "vae"};
  for (const auto& name : first) {
    if (auto it = reg.find(name); it != reg.end()) {
      py::module_ sub = m.def_submodule(name.c_str());
      it->second(sub);
    }
  }
  for (const auto& [name, fn] : reg) {
    if (name == first[0] || name == first[1]) continue;
    py::module_ sub = m.def_submodule(name.c_str());
    fn(sub);
  }
}
