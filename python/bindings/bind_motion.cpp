// assocvae._core.motion: basis-function features of joint trajectories.
#include <pybind11/eigen.h>

#include "common/parallel.hpp"
#include "motion/basis.hpp"
#include "registry.hpp"

namespace py = pybind11;
using assocvae::bind::CArray;
using assocvae::bind::check_ndim;
using assocvae::motion::BasisFeatures;
using assocvae::motion::BasisKind;

ASSOCVAE_BIND(motion, m) {
  m.doc() = "Basis-function approximation of joint trajectories (sigmoid / Gaussian bases).";
  py::class_<BasisFeatures>(m, "BasisFeatures")
      .def(py::init([](const std::string& kind, int n_basis, int n_steps, double rcond) {
             if (kind != "sigmoid" && kind != "gaussian")
               throw py::value_error("kind: must be 'sigmoid' or 'gaussian', got '" + kind + "'");
             return BasisFeatures(kind == "sigmoid" ? BasisKind::Sigmoid : BasisKind::Gaussian,
                                  n_basis, n_steps, rcond);
           }),
           py::arg("kind"), py::arg("n_basis"), py::arg("n_steps"), py::arg("rcond") = 1e-10)
      .def_property_readonly("n_basis", &BasisFeatures::n_basis)
      .def_property_readonly("n_steps", &BasisFeatures::n_steps)
      .def_property_readonly("n_weights", &BasisFeatures::n_weights)
      .def_property_readonly("rank", &BasisFeatures::rank)
      .def_property_readonly(
          "design", [](const BasisFeatures& b) { return assocvae::RowMatrixXd(b.design()); })
      .def_property_readonly("pinv",
                             [](const BasisFeatures& b) { return assocvae::RowMatrixXd(b.pinv()); })
      .def(
          "fit",
          [](const BasisFeatures& b, CArray<double> q, int threads) {
            check_ndim(q, 3, "q");
            if (q.shape(1) != b.n_steps())
              throw py::value_error("q: expected " + std::to_string(b.n_steps()) +
                                    " time steps on axis 1, got " + std::to_string(q.shape(1)));
            const py::ssize_t N = q.shape(0);
            const int J = static_cast<int>(q.shape(2));
            CArray<double> w({N, py::ssize_t(J) * b.n_weights()});
            const double* qp = q.data();
            double* wp = w.mutable_data();
            {
              py::gil_scoped_release release;
              b.fit(qp, N, J, wp, threads);
            }
            return w;
          },
          py::arg("q"), py::arg("threads") = 0, "q (N, T, J) -> weights (N, J * (K + 1)).")
      .def(
          "evaluate",
          [](const BasisFeatures& b, CArray<double> w, int threads) {
            check_ndim(w, 2, "w");
            const int W = b.n_weights();
            if (w.shape(1) % W != 0 || w.shape(1) == 0)
              throw py::value_error("w: axis 1 must be a positive multiple of " +
                                    std::to_string(W) + ", got " + std::to_string(w.shape(1)));
            const py::ssize_t N = w.shape(0);
            const int J = static_cast<int>(w.shape(1) / W);
            CArray<double> q({N, py::ssize_t(b.n_steps()), py::ssize_t(J)});
            const double* wp = w.data();
            double* qp = q.mutable_data();
            {
              py::gil_scoped_release release;
              b.evaluate(wp, N, J, qp, threads);
            }
            return q;
          },
          py::arg("w"), py::arg("threads") = 0, "weights (N, J * (K + 1)) -> q (N, T, J).");
}
