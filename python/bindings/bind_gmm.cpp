// assocvae._core.gmm: Gaussian mixtures (EM), PCA and Gaussian mixture regression.
// Covariances cross the boundary as (K, D, D) (full) or (K, D) (diag) arrays.
#include <pybind11/functional.h>
#include <pybind11/stl.h>

#include <string>
#include <tuple>

#include "common/eigen.hpp"
#include "gmm/gmm.hpp"
#include "gmm/kernel.hpp"
#include "registry.hpp"

namespace py = pybind11;
using namespace assocvae;
using assocvae::bind::CArray;

namespace {

using RMap = Eigen::Map<const RowMatrixXd>;

RMap as_matrix(const CArray<double>& a, const char* name) {
  bind::check_ndim(a, 2, name);
  return RMap(a.data(), a.shape(0), a.shape(1));
}

gmm::CovType cov_type(const std::string& s) { return gmm::parse_cov_type(s); }

py::array_t<double> to_numpy(const RowMatrixXd& m) {
  py::array_t<double> a({m.rows(), m.cols()});
  std::copy(m.data(), m.data() + m.size(), a.mutable_data());
  return a;
}

py::array_t<double> to_numpy(const Eigen::VectorXd& v) {
  py::array_t<double> a(v.size());
  std::copy(v.data(), v.data() + v.size(), a.mutable_data());
  return a;
}

py::array_t<double> covs_to_numpy(const gmm::Mixture& m) {
  if (m.type == gmm::CovType::Diag) return to_numpy(m.covariances);
  const auto K = m.means.rows(), D = m.means.cols();
  py::array_t<double> a({K, D, D});
  std::copy(m.covariances.data(), m.covariances.data() + m.covariances.size(), a.mutable_data());
  return a;
}

gmm::Mixture make_mixture(const CArray<double>& weights, const CArray<double>& means,
                          const CArray<double>& covariances, const std::string& type) {
  gmm::Mixture m;
  m.type = cov_type(type);
  bind::check_ndim(weights, 1, "weights");
  auto M = as_matrix(means, "means");
  const auto K = M.rows(), D = M.cols();
  bind::check_dim(weights, 0, K, "weights");
  m.weights = Eigen::Map<const Eigen::VectorXd>(weights.data(), K);
  m.means = M;
  if (m.type == gmm::CovType::Full) {
    bind::check_ndim(covariances, 3, "covariances");
    bind::check_dim(covariances, 0, K, "covariances");
    bind::check_dim(covariances, 1, D, "covariances");
    bind::check_dim(covariances, 2, D, "covariances");
    m.covariances = RMap(covariances.data(), K * D, D);
  } else {
    bind::check_ndim(covariances, 2, "covariances");
    bind::check_dim(covariances, 0, K, "covariances");
    bind::check_dim(covariances, 1, D, "covariances");
    m.covariances = RMap(covariances.data(), K, D);
  }
  m.validate();
  return m;
}

py::dict result_dict(const gmm::FitResult& r) {
  py::dict d;
  d["weights"] = to_numpy(r.mixture.weights);
  d["means"] = to_numpy(r.mixture.means);
  d["covariances"] = covs_to_numpy(r.mixture);
  d["converged"] = r.converged;
  d["n_iter"] = r.n_iter;
  d["lower_bound"] = r.lower_bound;
  d["history"] = r.history;
  d["repaired"] = r.repaired;
  d["empty"] = r.empty;
  d["best_init"] = r.best_init;
  return d;
}

gmm::Progress wrap_progress(const py::object& cb) {
  if (cb.is_none()) return nullptr;
  return [cb](int init, int it, double lb) {
    py::gil_scoped_acquire gil;
    py::object r = cb(init, it, lb);
    return r.is_none() ? true : r.cast<bool>();
  };
}

}  // namespace

ASSOCVAE_BIND(gmm, m) {
  m.doc() = "Gaussian mixtures by EM (full/diag), PCA and Gaussian mixture regression, float64.";

  m.def(
      "build_info",
      [] {
        py::dict d;
#ifdef __AVX2__
        d["compiled_avx2"] = true;
#else
        d["compiled_avx2"] = false;
#endif
#ifdef __AVX512F__
        d["compiled_avx512"] = true;
#else
        d["compiled_avx512"] = false;
#endif
        d["runtime_avx2_kernel"] = gmm::abt_uses_avx2();
        d["abt_kernel"] = gmm::abt_isa();
        return d;
      },
      "How the GEMM-bound kernels were built: compile-time SIMD, whether the run-time AVX2 "
      "kernel is used, and abt_kernel: the diagonal E-step GEMM kernel chosen at run time "
      "('avx512', 'avx2' or 'eigen').");

  bind::settings_class(
      py::class_<gmm::FitOptions>(m, "FitOptions",
                                  "EM settings (cpp/gmm/gmm.hpp): the engine's "
                                  "defaults, read/write fields, validate() raises "
                                  "ValueError naming the first bad setting.")
          .def_readwrite("max_iter", &gmm::FitOptions::max_iter)
          .def_readwrite("tol", &gmm::FitOptions::tol)
          .def_readwrite("reg_covar", &gmm::FitOptions::reg_covar)
          .def_readwrite("n_init", &gmm::FitOptions::n_init)
          .def_property(
              "init_params",
              [](const gmm::FitOptions& o) { return std::string(gmm::to_string(o.init)); },
              [](gmm::FitOptions& o, const std::string& s) { o.init = gmm::parse_init(s); },
              "'kmeans', 'k-means++', 'random' or 'random_from_data'.")
          .def_readwrite("kmeans_iter", &gmm::FitOptions::kmeans_iter)
          .def_readwrite("kmeans_tol", &gmm::FitOptions::kmeans_tol)
          .def_readwrite("kmeans_refine", &gmm::FitOptions::kmeans_refine)
          .def_readwrite("seed", &gmm::FitOptions::seed)
          .def_readwrite("threads", &gmm::FitOptions::threads));

  m.def(
      "fit",
      [](const CArray<double>& X, int K, const std::string& type, const gmm::FitOptions& opt,
         const py::object& progress) {
        auto Xm = as_matrix(X, "X");
        auto ct = cov_type(type);
        auto cb = wrap_progress(progress);
        gmm::FitResult r;
        {
          py::gil_scoped_release nogil;
          r = gmm::fit(Xm, K, ct, opt, cb);
        }
        return result_dict(r);
      },
      py::arg("X"), py::arg("n_components"), py::arg("covariance_type"), py::arg("options"),
      py::arg("progress") = py::none(),
      "EM from options.n_init starts made by options.init_params; returns a dict of the fitted "
      "parameters and diagnostics.");

  m.def(
      "fit_from",
      [](const CArray<double>& X, const CArray<double>& w, const CArray<double>& mu,
         const CArray<double>& cov, const std::string& type, const gmm::FitOptions& opt,
         const py::object& progress) {
        auto Xm = as_matrix(X, "X");
        auto mix = make_mixture(w, mu, cov, type);
        auto cb = wrap_progress(progress);
        gmm::FitResult r;
        {
          py::gil_scoped_release nogil;
          r = gmm::fit_from(Xm, mix, opt, cb);
        }
        return result_dict(r);
      },
      py::arg("X"), py::arg("weights"), py::arg("means"), py::arg("covariances"),
      py::arg("covariance_type"), py::arg("options"), py::arg("progress") = py::none(),
      "EM started from the given parameters (options: max_iter, tol, reg_covar, threads).");

  m.def(
      "log_prob",
      [](const CArray<double>& w, const CArray<double>& mu, const CArray<double>& cov,
         const std::string& type, const CArray<double>& X, bool normalize, int threads) {
        auto mix = make_mixture(w, mu, cov, type);
        auto Xm = as_matrix(X, "X");
        RowMatrixXd out;
        Eigen::VectorXd lse;
        int repaired = 0;
        {
          py::gil_scoped_release nogil;
          repaired = mix.refresh(1e-10);
          gmm::weighted_log_prob(mix, Xm, out, lse, normalize, threads);
        }
        return py::make_tuple(to_numpy(out), to_numpy(lse), repaired);
      },
      py::arg("weights"), py::arg("means"), py::arg("covariances"), py::arg("covariance_type"),
      py::arg("X"), py::arg("normalize"), py::arg("threads"),
      "(log w_k N(x_i; k) or log-responsibilities (N, K), log p(x_i) (N,), repaired count).");

  m.def(
      "score_samples",
      [](const CArray<double>& w, const CArray<double>& mu, const CArray<double>& cov,
         const std::string& type, const CArray<double>& X, int threads) {
        auto mix = make_mixture(w, mu, cov, type);
        auto Xm = as_matrix(X, "X");
        const auto N = Xm.rows();
        py::array_t<double> res(N);
        double* dst = res.mutable_data();
        {
          py::gil_scoped_release nogil;
          mix.refresh(1e-10);
          // Row blocks bound the N x K scratch to 8192 x K.
          RowMatrixXd out;
          Eigen::VectorXd lse;
          const Eigen::Index B = 8192;
          for (Eigen::Index r0 = 0; r0 < N; r0 += B) {
            const auto n = std::min(B, N - r0);
            gmm::weighted_log_prob(mix, Xm.middleRows(r0, n), out, lse, false, threads);
            std::copy(lse.data(), lse.data() + n, dst + r0);
          }
        }
        return res;
      },
      py::arg("weights"), py::arg("means"), py::arg("covariances"), py::arg("covariance_type"),
      py::arg("X"), py::arg("threads"),
      "log p(x_i) (N,), in row blocks (memory O(K) per row block).");

  m.def(
      "sample",
      [](const CArray<double>& w, const CArray<double>& mu, const CArray<double>& cov,
         const std::string& type, int n, std::uint64_t seed) {
        auto mix = make_mixture(w, mu, cov, type);
        mix.refresh(1e-10);
        RowMatrixXd X;
        std::vector<int> labels;
        gmm::sample(mix, n, seed, X, labels);
        return py::make_tuple(to_numpy(X), py::array_t<int>(labels.size(), labels.data()));
      },
      py::arg("weights"), py::arg("means"), py::arg("covariances"), py::arg("covariance_type"),
      py::arg("n_samples"), py::arg("seed"), "Draw samples and their component labels.");

  m.def(
      "kmeans_labels",
      [](const CArray<double>& X, int K, int kmeans_iter, std::uint64_t seed, int threads,
         double tol, bool refine) {
        auto Xm = as_matrix(X, "X");
        std::vector<int> l;
        {
          py::gil_scoped_release nogil;
          l = gmm::kmeans_labels(Xm, K, kmeans_iter, seed, threads, tol, refine);
        }
        return py::array_t<int>(l.size(), l.data());
      },
      py::arg("X"), py::arg("n_components"), py::arg("kmeans_iter"), py::arg("seed"),
      py::arg("threads"), py::arg("tol") = 1e-4, py::arg("refine") = true,
      "Greedy k-means++ seeding plus at most kmeans_iter Lloyd iterations (stopping on "
      "convergence): hard labels.");

  m.def(
      "kmeans",
      [](const CArray<double>& X, int K, int max_iter, double tol, std::uint64_t seed, int threads,
         const py::object& centres, bool refine) {
        auto Xm = as_matrix(X, "X");
        gmm::KMeansResult r;
        if (!centres.is_none()) {
          RowMatrixXd C = as_matrix(centres.cast<CArray<double>>(), "centres");
          py::gil_scoped_release nogil;
          r = gmm::kmeans_from(Xm, C, max_iter, tol, threads);
        } else {
          py::gil_scoped_release nogil;
          r = gmm::kmeans(Xm, K, max_iter, tol, seed, threads, refine);
        }
        py::dict d;
        d["labels"] = py::array_t<int>(r.labels.size(), r.labels.data());
        d["centres"] = to_numpy(r.centres);
        d["inertia"] = r.inertia;
        d["n_iter"] = r.n_iter;
        d["converged"] = r.converged;
        d["relocated"] = r.relocated;
        d["moves"] = r.moves;
        return d;
      },
      py::arg("X"), py::arg("n_clusters"), py::arg("max_iter"), py::arg("tol"), py::arg("seed"),
      py::arg("threads"), py::arg("centres") = py::none(), py::arg("refine") = true,
      "Lloyd's k-means from greedy k-means++ seeds, with split-and-merge rounds when refine "
      "(or Lloyd alone from `centres`): a dict of labels, centres, inertia, n_iter, "
      "converged, relocated, moves.");

  m.def(
      "kmeanspp_seeds",
      [](const CArray<double>& X, int K, std::uint64_t seed, int threads, int n_trials) {
        auto Xm = as_matrix(X, "X");
        std::vector<std::ptrdiff_t> s;
        {
          py::gil_scoped_release nogil;
          s = gmm::kmeanspp_seeds(Xm, K, seed, threads, n_trials);
        }
        std::vector<std::int64_t> out(s.begin(), s.end());
        return py::array_t<std::int64_t>(out.size(), out.data());
      },
      py::arg("X"), py::arg("n_clusters"), py::arg("seed"), py::arg("threads"),
      py::arg("n_trials") = 0,
      "Greedy k-means++ seeding: the row indices of the K seeds (n_trials <= 0: 2 + log K "
      "candidates per step).");

  m.def(
      "pca_fit",
      [](const CArray<double>& X, double variance, int n_components, int threads) {
        auto Xm = as_matrix(X, "X");
        gmm::Pca p;
        {
          py::gil_scoped_release nogil;
          p = gmm::pca_fit(Xm, variance, n_components, threads);
        }
        py::dict d;
        d["mean"] = to_numpy(p.mean);
        d["components"] = to_numpy(p.components);
        d["explained_variance"] = to_numpy(p.explained_variance);
        d["total_variance"] = p.total_variance;
        return d;
      },
      py::arg("X"), py::arg("variance"), py::arg("n_components"), py::arg("threads"),
      "PCA keeping `variance` of the total (or n_components > 0 directions).");

  auto make_pca = [](const CArray<double>& mean, const CArray<double>& comps) {
    gmm::Pca p;
    bind::check_ndim(mean, 1, "mean");
    auto C = as_matrix(comps, "components");
    bind::check_dim(mean, 0, C.cols(), "mean");
    p.mean = Eigen::Map<const Eigen::VectorXd>(mean.data(), mean.shape(0));
    p.components = C;
    return p;
  };
  // pca_transform (X -> Z) and pca_inverse (Z -> X): the same conversion around one call
  using PcaMap = RowMatrixXd (*)(const gmm::Pca&, CRef<RowMatrixXd>, int);
  for (auto [name, arg, fn] :
       {std::tuple<const char*, const char*, PcaMap>{"pca_transform", "X", &gmm::pca_transform},
        std::tuple<const char*, const char*, PcaMap>{"pca_inverse", "Z", &gmm::pca_inverse}}) {
    const std::string what = arg;
    m.def(
        name,
        [make_pca, fn, what](const CArray<double>& mean, const CArray<double>& comps,
                             const CArray<double>& A, int threads) {
          auto p = make_pca(mean, comps);
          auto Am = as_matrix(A, what.c_str());
          RowMatrixXd R;
          {
            py::gil_scoped_release nogil;
            R = fn(p, Am, threads);
          }
          return to_numpy(R);
        },
        py::arg("mean"), py::arg("components"), py::arg(arg), py::arg("threads"));
  }

  m.def(
      "gmr_conditional",
      [](const CArray<double>& w, const CArray<double>& mu, const CArray<double>& cov,
         const std::string& type, const std::vector<int>& in_dims,
         const std::vector<int>& out_dims) {
        auto mix = make_mixture(w, mu, cov, type);
        gmm::Gmr g = gmm::gmr_build(mix, in_dims, out_dims);
        const auto K = mix.means.rows();
        const auto I = static_cast<py::ssize_t>(in_dims.size());
        const auto O = static_cast<py::ssize_t>(out_dims.size());
        py::array_t<double> A({K, O, I}), S({K, O, O});
        std::copy(g.regression.data(), g.regression.data() + g.regression.size(), A.mutable_data());
        std::copy(g.cond_cov.data(), g.cond_cov.data() + g.cond_cov.size(), S.mutable_data());
        return py::make_tuple(to_numpy(g.mean_out), A, S);
      },
      py::arg("weights"), py::arg("means"), py::arg("covariances"), py::arg("covariance_type"),
      py::arg("in_dims"), py::arg("out_dims"),
      "(mu_out (K, O), regression A_k (K, O, I), conditional covariances S_k (K, O, O)).");

  m.def(
      "gmr_predict",
      [](const CArray<double>& w, const CArray<double>& mu, const CArray<double>& cov,
         const std::string& type, const std::vector<int>& in_dims, const std::vector<int>& out_dims,
         const CArray<double>& X_in, bool return_gating, bool return_components, int threads) {
        auto mix = make_mixture(w, mu, cov, type);
        auto Xm = as_matrix(X_in, "X_in");
        RowMatrixXd mean, gating, comps;
        {
          py::gil_scoped_release nogil;
          gmm::Gmr g = gmm::gmr_build(mix, in_dims, out_dims);
          gmm::gmr_predict(g, Xm, mean, return_gating ? &gating : nullptr,
                           return_components ? &comps : nullptr, threads);
        }
        py::object G = return_gating ? py::object(to_numpy(gating)) : py::none();
        py::object C = py::none();
        if (return_components) {
          const auto N = Xm.rows(), K = mix.means.rows();
          const auto O = static_cast<py::ssize_t>(out_dims.size());
          py::array_t<double> a({N, K, O});
          std::copy(comps.data(), comps.data() + comps.size(), a.mutable_data());
          C = a;
        }
        return py::make_tuple(to_numpy(mean), G, C);
      },
      py::arg("weights"), py::arg("means"), py::arg("covariances"), py::arg("covariance_type"),
      py::arg("in_dims"), py::arg("out_dims"), py::arg("X_in"), py::arg("return_gating"),
      py::arg("return_components"), py::arg("threads"),
      "GMR: (mean prediction (N, O), log gating (N, K) or None, component means (N, K, O) or "
      "None).");
}
