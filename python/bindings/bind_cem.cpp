// assocvae._core.cem: the cross-entropy optimiser and latent-space completion.
#include <memory>
#include <string>

#include "cem/cem.hpp"
#include "cem/completion.hpp"
#include "cem/vae_completion.hpp"
#include "common/eigen.hpp"
#include "registry.hpp"

namespace py = pybind11;
using namespace assocvae;
using assocvae::bind::CArray;

namespace {

template <typename M>
py::array_t<typename M::Scalar> to_numpy(const M& m) {
  using S = typename M::Scalar;
  if constexpr (M::ColsAtCompileTime == 1) {
    py::array_t<S> a(static_cast<py::ssize_t>(m.size()));
    std::copy(m.data(), m.data() + m.size(), a.mutable_data());
    return a;
  } else {
    Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> r = m;
    py::array_t<S> a({static_cast<py::ssize_t>(r.rows()), static_cast<py::ssize_t>(r.cols())});
    std::copy(r.data(), r.data() + r.size(), a.mutable_data());
    return a;
  }
}

py::dict result_dict(const cem::Result& r) {
  py::dict d;
  d["best"] = to_numpy(r.best);
  d["best_cost"] = r.best_cost;
  d["mean"] = to_numpy(r.mean);
  d["covariance"] = to_numpy(r.covariance);
  d["start_cost"] = r.start_cost;
  d["final_mean_cost"] = r.final_mean_cost;
  d["iterations_run"] = r.iterations_run;
  d["converged"] = r.converged;
  d["evaluations"] = r.evaluations;
  d["mean_history"] = to_numpy(r.history.mean);
  d["best_sample_history"] = to_numpy(r.history.best_sample);
  d["best_sample_cost_history"] = to_numpy(r.history.best_sample_cost);
  d["mean_sample_cost_history"] = to_numpy(r.history.mean_sample_cost);
  d["best_cost_history"] = to_numpy(r.history.best_cost);
  d["max_std_history"] = to_numpy(r.history.max_std);
  return d;
}

py::dict completion_dict(const cem::CompletionResult& r) {
  py::dict d;
  d["best_latent"] = to_numpy(r.best_latent);
  d["best_cost"] = r.best_cost;
  d["prior_term"] = r.prior_term;
  d["data_term"] = r.data_term;
  d["decoded"] = to_numpy(r.decoded);
  d["recovered"] = to_numpy(r.recovered);
  d["iteration_images"] = to_numpy(r.iteration_images);
  d["iteration_latents"] = to_numpy(r.iteration_latents);
  d["best_cost_history"] = to_numpy(r.best_cost_history);
  d["mean_cost_history"] = to_numpy(r.mean_cost_history);
  d["start_cost"] = r.start_cost;
  d["iterations_run"] = r.iterations_run;
  d["converged"] = r.converged;
  d["evaluations"] = r.evaluations;
  return d;
}

// A cost given as a Python callable: (S, d) float64 -> (S,) float64. Runs with the GIL held.
class PyCost : public cem::BatchCost {
 public:
  PyCost(py::function fn, int d) : fn_(std::move(fn)), d_(d) {}
  int dim() const override { return d_; }
  void evaluate(CRef<RowMatrixXd> z, Eigen::Ref<VectorXd> costs) override {
    CArray<double> zin({static_cast<py::ssize_t>(z.rows()), static_cast<py::ssize_t>(d_)});
    std::copy(z.data(), z.data() + z.size(), zin.mutable_data());
    CArray<double> out = fn_(zin).cast<CArray<double>>();
    if (out.ndim() != 1 || out.shape(0) != z.rows())
      throw py::value_error("cost: the callable must return " + std::to_string(z.rows()) +
                            " costs (a 1-D array), got shape of " + std::to_string(out.ndim()) +
                            " dimensions");
    for (Eigen::Index i = 0; i < z.rows(); ++i) costs[i] = out.data()[i];
  }

 private:
  py::function fn_;
  int d_;
};

// A decoder given as a Python callable: (S, d) float32 -> (S, n). GIL held.
class PyDecoder : public cem::BatchDecoder {
 public:
  PyDecoder(py::function fn, int d, int n) : fn_(std::move(fn)), d_(d), n_(n) {}
  int latent_dim() const override { return d_; }
  int output_dim() const override { return n_; }
  void decode(CRef<RowMatrixXf> z, Eigen::Ref<RowMatrixXf> x) override {
    CArray<float> zin({static_cast<py::ssize_t>(z.rows()), static_cast<py::ssize_t>(d_)});
    for (Eigen::Index i = 0; i < z.rows(); ++i)
      for (int j = 0; j < d_; ++j) zin.mutable_data()[i * d_ + j] = z(i, j);
    CArray<float> out = fn_(zin).cast<CArray<float>>();
    if (out.ndim() != 2 || out.shape(0) != z.rows() || out.shape(1) != n_)
      throw py::value_error("decode: the callable must return an array of shape (" +
                            std::to_string(z.rows()) + ", " + std::to_string(n_) + ")");
    for (Eigen::Index i = 0; i < z.rows(); ++i)
      for (int j = 0; j < n_; ++j) x(i, j) = out.data()[i * n_ + j];
  }

 private:
  py::function fn_;
  int d_, n_;
};

Eigen::Map<const RowMatrixXf> map2(const CArray<float>& a) {
  return {a.data(), static_cast<Eigen::Index>(a.shape(0)), static_cast<Eigen::Index>(a.shape(1))};
}

}  // namespace

ASSOCVAE_BIND(cem, m) {
  m.doc() = "Cross-entropy method over R^d and latent-space completion of occluded inputs (eq. 8).";

  bind::settings_class(
      py::class_<cem::Options>(
          m, "Options", bind::settings_doc("Cross-entropy settings", "cpp/cem/cem.hpp").c_str())
          .def_readwrite("samples", &cem::Options::samples)
          .def_readwrite("iterations", &cem::Options::iterations)
          .def_property(
              "weighting",
              [](const cem::Options& o) { return std::string(cem::to_string(o.weighting)); },
              [](cem::Options& o, const std::string& s) { o.weighting = cem::parse_weighting(s); },
              "'elite' (top-k refit) or 'exponential'.")
          .def_readwrite("elite", &cem::Options::elite,
                         "k of the elite refit (0: samples // 4, at least 2).")
          .def_property_readonly("elite_count", &cem::Options::elite_count, "The k the refit uses.")
          .def_readwrite("temperature", &cem::Options::temperature)
          .def_property(
              "covariance",
              [](const cem::Options& o) { return std::string(cem::to_string(o.covariance)); },
              [](cem::Options& o, const std::string& s) {
                o.covariance = cem::parse_covariance(s);
              },
              "'diagonal' or 'full'.")
          .def_readwrite("smoothing", &cem::Options::smoothing)
          .def_readwrite("variance_floor", &cem::Options::variance_floor)
          .def_readwrite("std_tolerance", &cem::Options::std_tolerance)
          .def_readwrite("cost_tolerance", &cem::Options::cost_tolerance)
          .def_readwrite("patience", &cem::Options::patience)
          .def_readwrite("seed", &cem::Options::seed));

  bind::settings_class(py::class_<cem::CompletionOptions>(
                           m, "CompletionOptions",
                           "Completion settings (cpp/cem/completion.hpp): the search's Options "
                           "in `cem` plus the objective's; validate() checks both.")
                           .def_readwrite("cem", &cem::CompletionOptions::cem)
                           .def_readwrite("eta", &cem::CompletionOptions::eta)
                           .def_property(
                               "distance",
                               [](const cem::CompletionOptions& o) {
                                 return std::string(cem::to_string(o.distance));
                               },
                               [](cem::CompletionOptions& o, const std::string& s) {
                                 o.distance = cem::parse_distance(s);
                               },
                               "'euclidean', 'squared' or 'mean_squared'.")
                           .def_readwrite("initial_std", &cem::CompletionOptions::initial_std)
                           .def_property(
                               "snapshot",
                               [](const cem::CompletionOptions& o) {
                                 return std::string(cem::to_string(o.snapshot));
                               },
                               [](cem::CompletionOptions& o, const std::string& s) {
                                 o.snapshot = cem::parse_snapshot(s);
                               },
                               "'mean' or 'best'."));

  m.def(
      "minimize",
      [](py::function cost, CArray<double> mean0, CArray<double> spread,
         const cem::Options& options) {
        bind::check_ndim(mean0, 1, "mean0");
        const int d = static_cast<int>(mean0.shape(0));
        cem::Optimizer opt(d, options);
        PyCost c(std::move(cost), d);
        Eigen::Map<const VectorXd> m0(mean0.data(), d);
        cem::Result r;
        if (spread.ndim() == 1) {
          bind::check_dim(spread, 0, d, "std0");
          r = opt.minimize(c, m0, Eigen::Map<const VectorXd>(spread.data(), d));
        } else {
          bind::check_ndim(spread, 2, "cov0");
          bind::check_dim(spread, 0, d, "cov0");
          bind::check_dim(spread, 1, d, "cov0");
          r = opt.minimize_full(c, m0, Eigen::Map<const RowMatrixXd>(spread.data(), d, d));
        }
        return result_dict(r);
      },
      py::arg("cost"), py::arg("mean0"), py::arg("spread"), py::arg("options"),
      "Minimise cost((S, d) array) -> (S,) costs from N(mean0, diag(spread^2)) (spread 1-D) or\n"
      "N(mean0, spread) (spread (d, d)); options: the optimiser's Options. Returns a dict.");

  m.def(
      "complete_callback",
      [](py::function decode, int output_dim, CArray<float> starts, CArray<float> images,
         CArray<float> masks, const cem::CompletionOptions& o) {
        bind::check_ndim(starts, 2, "starts");
        bind::check_ndim(images, 2, "images");
        bind::check_ndim(masks, 2, "masks");
        const int d = static_cast<int>(starts.shape(1));
        cem::DecoderFactory make = [&]() -> std::unique_ptr<cem::BatchDecoder> {
          return std::make_unique<PyDecoder>(decode, d, output_dim);
        };
        // One thread: the callable needs the GIL.
        auto res = cem::complete_batch(make, map2(starts), map2(images), map2(masks), o, 1);
        py::list out;
        for (const auto& r : res) out.append(completion_dict(r));
        return out;
      },
      py::arg("decode"), py::arg("output_dim"), py::arg("starts"), py::arg("images"),
      py::arg("masks"), py::arg("options"),
      "Complete each row of images (N, n) under masks (N, n) from starts (N, d) with a Python\n"
      "decoder decode((S, d) float32) -> (S, n). Returns a list of dicts.");

  m.def(
      "complete_vae",
      [](const vae::Model& model, py::object starts_obj, CArray<float> images, CArray<float> masks,
         const cem::CompletionOptions& o, int threads) {
        bind::check_ndim(images, 2, "images");
        bind::check_ndim(masks, 2, "masks");
        const int D = model.input_dim(vae::Modality::Image);
        bind::check_dim(images, 1, D, "images");
        bind::check_dim(masks, 1, D, "masks");
        o.validate();
        const bool have_starts = !starts_obj.is_none();
        CArray<float> starts;
        if (have_starts) {
          starts = starts_obj.cast<CArray<float>>();
          bind::check_ndim(starts, 2, "starts");
          bind::check_dim(starts, 0, images.shape(0), "starts");
          bind::check_dim(starts, 1, model.latent_dim(), "starts");
        }
        std::vector<cem::CompletionResult> res;
        RowMatrixXf enc;
        {
          py::gil_scoped_release release;
          if (have_starts) {
            res =
                cem::complete_batch_vae(model, map2(starts), map2(images), map2(masks), o, threads);
          } else {
            // Start from the encoder means of the observed (occluded) images.
            enc = cem::encode_image_means(model, map2(images), threads);
            res = cem::complete_batch_vae(model, enc, map2(images), map2(masks), o, threads);
          }
        }
        py::list out;
        for (std::size_t i = 0; i < res.size(); ++i) {
          py::dict d = completion_dict(res[i]);
          d["start_latent"] = have_starts ? to_numpy(VectorXf(map2(starts).row(i).transpose()))
                                          : to_numpy(VectorXf(enc.row(i).transpose()));
          out.append(d);
        }
        return out;
      },
      py::arg("model"), py::arg("starts"), py::arg("images"), py::arg("masks"), py::arg("options"),
      py::arg("threads") = 0,
      "Complete each row of images (N, image_dim) under masks (N, image_dim) with the VAE's image\n"
      "decoder, starting from starts (N, d) or, when None, the encoder means of the images; runs\n"
      "in C++ with the GIL released, images in parallel on `threads` threads (0 = all).");

  m.def("item_seed", &cem::item_seed, py::arg("seed"), py::arg("index"),
        "Seed used for item `index` of a batch run with `seed`.");
}
