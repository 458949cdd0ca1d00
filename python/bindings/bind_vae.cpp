// assocvae._core.vae: the associative VAE engine (cpp/vae).
//
// `Model` is the float32 model object; other bindings in this module accept
// it as `const assocvae::vae::Model&` (py::cast of the Python object), e.g.
//   const auto& model = obj.cast<const assocvae::vae::Model&>();
//   auto ws = model.make_workspace(rows);  model.decode(Modality::Image, z, n, out, ws);
// Inference methods release the GIL and split rows over the thread pool.
#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/parallel.hpp"
#include "registry.hpp"
#include "vae/gemm.hpp"
#include "vae/model.hpp"
#include "vae/trainer.hpp"

namespace py = pybind11;
using namespace assocvae;
using namespace assocvae::vae;
using assocvae::bind::CArray;

namespace {

Modality to_modality(const std::string& s) {
  if (s == "image") return Modality::Image;
  if (s == "motion") return Modality::Motion;
  throw py::value_error("modality must be 'image' or 'motion', got '" + s + "'");
}

const float* matrix(const CArray<float>& a, int cols, const char* name, py::ssize_t* rows) {
  if (a.ndim() != 2 || a.shape(1) != cols)
    throw py::value_error(
        std::string(name) + ": expected shape (N, " + std::to_string(cols) + "), got " +
        std::to_string(a.ndim()) + "-D array" +
        (a.ndim() == 2 ? " with " + std::to_string(a.shape(1)) + " columns" : ""));
  *rows = a.shape(0);
  return a.data();
}

py::dict losses_dict(const Losses& l) {
  py::dict d;
  d["total"] = l.total;
  d["recon_image"] = l.recon_image;
  d["kl_image"] = l.kl_image;
  d["recon_motion"] = l.recon_motion;
  d["kl_motion"] = l.kl_motion;
  d["assoc"] = l.assoc;
  d["rows"] = l.rows;
  return d;
}

const float* optional_data(const py::object& o, int cols, const char* name, py::ssize_t* rows,
                           CArray<float>* keep) {
  if (o.is_none()) return nullptr;
  *keep = o.cast<CArray<float>>();
  return matrix(*keep, cols, name, rows);
}

// Image and/or motion rows of one batch (either may be None), checked
// against the model: the arrays are kept alive while the pointers are used.
struct Pairs {
  CArray<float> kept_images, kept_motions;
  const float* images = nullptr;
  const float* motions = nullptr;
  std::size_t rows = 0;
  Pairs(const Model& model, const py::object& xv, const py::object& xm, const std::string& who) {
    py::ssize_t nv = -1, nm = -1;
    images = optional_data(xv, model.architecture().image_dim, "images", &nv, &kept_images);
    motions = optional_data(xm, model.architecture().motion_dim, "motions", &nm, &kept_motions);
    if (!images && !motions) throw py::value_error(who + ": images and motions are both None");
    if (images && motions && nv != nm)
      throw py::value_error(who + ": images and motions have different row counts (" +
                            std::to_string(nv) + " vs " + std::to_string(nm) + ")");
    const py::ssize_t n = images ? nv : nm;
    if (n < 1) throw py::value_error(who + ": no rows");
    rows = static_cast<std::size_t>(n);
  }
};

}  // namespace

ASSOCVAE_BIND(vae, m) {
  m.doc() = "Associative VAE engine: float32 networks, training with Adam, inference.";
  m.def(
      "best_isa", [] { return std::string(isa_name(best_isa())); },
      "The fastest GEMM kernel family this CPU supports ('avx512', 'avx2' or 'generic').");
  m.def(
      "isa_supported", [](const std::string& s) { return isa_supported(parse_isa(s)); },
      py::arg("isa"), "Whether this CPU can run the given kernel family.");

  m.def(
      "gemm",
      [](CArray<float> a, CArray<float> b, const std::string& isa, int repeat, bool trans_b,
         bool trans_a) {
        // a is (M, K), or (K, M) with trans_a; b is (K, N), or (N, K) with trans_b
        if (a.ndim() != 2 || b.ndim() != 2 || a.shape(trans_a ? 0 : 1) != b.shape(trans_b ? 1 : 0))
          throw py::value_error(std::string("gemm: expected a ") + (trans_a ? "(K, M)" : "(M, K)") +
                                " and b " + (trans_b ? "(N, K)" : "(K, N)"));
        ASSOCVAE_CHECK(repeat >= 1, "repeat must be >= 1");
        const int M = static_cast<int>(a.shape(trans_a ? 1 : 0)),
                  K = static_cast<int>(a.shape(trans_a ? 0 : 1)),
                  N = static_cast<int>(b.shape(trans_b ? 0 : 1));
        const Isa which = parse_isa(isa);
        ASSOCVAE_CHECK(isa_supported(which), "this CPU does not support ", isa);
        CArray<float> c({M, N});
        std::vector<float> pack(gemm_pack_size(M, N, K));
        const float* pa = a.data();
        const float* pb = b.data();
        float* pc = c.mutable_data();
        {
          py::gil_scoped_release nogil;
          for (int r = 0; r < repeat; ++r)
            gemm<float>(which, trans_a, trans_b, M, N, K, pa, trans_a ? M : K, pb, trans_b ? K : N,
                        pc, N, false, pack.data());
        }
        return c;
      },
      py::arg("a"), py::arg("b"), py::arg("isa") = "auto", py::arg("repeat") = 1,
      py::arg("trans_b") = false, py::arg("trans_a") = false,
      "C = op(A) op(B) (A^T with trans_a, B^T with trans_b) with the engine's single-thread GEMM, "
      "repeat times (for benchmarks and tests).");

  m.attr("MAX_LATENT_DIM") = Architecture::kMaxLatentDim;
  m.attr("MAX_WIDTH") = Architecture::kMaxWidth;
  m.attr("MAX_THREADS") = TrainOptions::kMaxThreads;
  bind::settings_class(
      py::class_<Architecture>(
          m, "Architecture",
          bind::settings_doc("Layer widths and the log-variance bound", "cpp/vae/model.hpp")
              .c_str())
          .def_readwrite("image_dim", &Architecture::image_dim)
          .def_readwrite("motion_dim", &Architecture::motion_dim)
          .def_readwrite("latent_dim", &Architecture::latent_dim)
          .def_readwrite("image_hidden", &Architecture::image_hidden)
          .def_readwrite("motion_hidden", &Architecture::motion_hidden)
          .def_readwrite("logvar_limit", &Architecture::logvar_limit));

  py::class_<Model>(m, "Model", R"doc(
Associative VAE parameters and inference (float32).

Model(architecture=Architecture(), seed=0) or Model(seed=0, **fields of Architecture):
Xavier-uniform weights, zero biases. Encoders map x to [mean | log-variance] (log-variance = L tanh(r / L)
of the raw output r, L = logvar_limit; 0: unbounded); decoders map z to image logits /
motion mean (standardised units). Inference methods are const and
thread-safe.)doc")
      .def(py::init([](const Architecture& a, std::uint64_t seed) {
             return std::make_unique<Model>(a, seed);
           }),
           py::arg("architecture") = Architecture(), py::arg("seed") = 0)
      .def(py::init([](std::uint64_t seed, const py::kwargs& kw) {
             return std::make_unique<Model>(bind::from_kwargs<Architecture>(kw), seed);
           }),
           py::arg("seed") = 0, "Model(seed=0, **architecture fields).")
      .def_property_readonly("architecture", &Model::architecture)
      .def_property_readonly("logvar_limit",
                             [](const Model& s) { return s.architecture().logvar_limit; })
      .def_property_readonly("image_dim", [](const Model& s) { return s.architecture().image_dim; })
      .def_property_readonly("motion_dim",
                             [](const Model& s) { return s.architecture().motion_dim; })
      .def_property_readonly("latent_dim",
                             [](const Model& s) { return s.architecture().latent_dim; })
      .def_property_readonly("image_hidden",
                             [](const Model& s) { return s.architecture().image_hidden; })
      .def_property_readonly("motion_hidden",
                             [](const Model& s) { return s.architecture().motion_hidden; })
      .def_property_readonly("num_params", &Model::num_params)
      .def_property(
          "isa", [](const Model& s) { return std::string(isa_name(s.isa())); },
          [](Model& s, const std::string& v) { s.set_isa(parse_isa(v)); },
          "GEMM kernel family used by this model ('avx512', 'avx2', 'generic'; set 'auto' for the "
          "best).")
      .def("initialize", &Model::initialize, py::arg("seed"),
           "Re-draw all weights (Xavier-uniform) and zero the biases.")
      .def(
          "param_shapes",
          [](const Model& s) {
            py::dict d;
            for (const auto& p : s.param_info())
              d[py::str(p.name)] = p.cols ? py::tuple(py::make_tuple(p.rows, p.cols))
                                          : py::tuple(py::make_tuple(p.rows));
            return d;
          },
          "Name -> shape of every weight/bias block, in storage order.")
      .def(
          "get_params",
          [](const Model& s) {
            py::dict d;
            for (const auto& p : s.param_info()) {
              CArray<float> a = p.cols ? CArray<float>({p.rows, p.cols}) : CArray<float>({p.rows});
              std::memcpy(a.mutable_data(), s.params() + p.offset, sizeof(float) * p.size());
              d[py::str(p.name)] = a;
            }
            return d;
          },
          "Copies of every weight/bias block as a dict name -> float32 array.")
      .def(
          "set_params",
          [](Model& s, const py::dict& d) {
            // check everything first, then copy, so a bad dict changes nothing
            std::vector<CArray<float>> arrays;
            for (const auto& p : s.param_info()) {
              if (!d.contains(p.name))
                throw py::value_error("set_params: missing array '" + p.name + "'");
              auto a = d[py::str(p.name)].cast<CArray<float>>();
              const bool ok = p.cols
                                  ? (a.ndim() == 2 && a.shape(0) == p.rows && a.shape(1) == p.cols)
                                  : (a.ndim() == 1 && a.shape(0) == p.rows);
              if (!ok)
                throw py::value_error("set_params: array '" + p.name +
                                      "' has the wrong shape (expected (" + std::to_string(p.rows) +
                                      (p.cols ? ", " + std::to_string(p.cols) : std::string(",")) +
                                      "))");
              for (py::ssize_t i = 0; i < a.size(); ++i)
                if (!std::isfinite(a.data()[i]))
                  throw py::value_error("set_params: array '" + p.name + "' contains NaN or Inf");
              arrays.push_back(a);
            }
            for (std::size_t k = 0; k < arrays.size(); ++k) {
              const auto& p = s.param_info()[k];
              std::memcpy(s.params() + p.offset, arrays[k].data(), sizeof(float) * p.size());
            }
          },
          py::arg("params"), "Replace every weight/bias block from a dict name -> array.")
      .def(
          "encode",
          [](const Model& s, const std::string& modality, CArray<float> x, int threads) {
            const Modality mod = to_modality(modality);
            py::ssize_t n;
            const float* px = matrix(x, s.input_dim(mod), "x", &n);
            const int d = s.latent_dim();
            CArray<float> mean({n, static_cast<py::ssize_t>(d)}),
                lv({n, static_cast<py::ssize_t>(d)});
            float* pm = mean.mutable_data();
            float* pl = lv.mutable_data();
            {
              py::gil_scoped_release nogil;
              s.encode_rows(mod, px, n, pm, pl, threads);
            }
            return py::make_tuple(mean, lv);
          },
          py::arg("modality"), py::arg("x"), py::arg("threads") = 0,
          "q(z|x): (mean, log_var), each (N, latent_dim), for x of shape (N, D).")
      .def(
          "decode",
          [](const Model& s, const std::string& modality, CArray<float> z, int threads,
             bool logits) {
            const Modality mod = to_modality(modality);
            py::ssize_t n;
            const int d = s.latent_dim(), D = s.input_dim(mod);
            const float* pz = matrix(z, d, "z", &n);
            CArray<float> out({n, static_cast<py::ssize_t>(D)});
            float* po = out.mutable_data();
            {
              py::gil_scoped_release nogil;
              s.decode_rows(mod, pz, n, po, logits, threads);
            }
            return out;
          },
          py::arg("modality"), py::arg("z"), py::arg("threads") = 0, py::arg("logits") = false,
          "Decoder output (N, D) for latents z (N, latent_dim): image probabilities (or logits), "
          "or the standardised motion mean.")
      .def(
          "cross",
          [](const Model& s, const std::string& src, const std::string& dst, CArray<float> x,
             int threads, bool logits, std::optional<CArray<double>> scale,
             std::optional<CArray<double>> shift) {
            const Modality from = to_modality(src), to = to_modality(dst);
            py::ssize_t n;
            const float* px = matrix(x, s.input_dim(from), "x", &n);
            const int D = s.input_dim(to);
            if (scale.has_value() != shift.has_value())
              throw py::value_error("cross: give scale and shift together");
            if (scale && (scale->size() != D || shift->size() != D))
              throw py::value_error("cross: scale and shift need " + std::to_string(D) + " values");
            CArray<float> out({n, static_cast<py::ssize_t>(D)});
            float* po = out.mutable_data();
            float lo = 0.0f, hi = 0.0f;
            {
              py::gil_scoped_release nogil;
              // the input's extremes, read in the same call (NaN if any value is NaN)
              const std::size_t len = static_cast<std::size_t>(n) * s.input_dim(from);
              bool nan = false;
              lo = len ? px[0] : 0.0f;
              hi = lo;
              for (std::size_t i = 0; i < len; ++i) {
                const float v = px[i];
                nan = nan || v != v;
                lo = std::min(lo, v);
                hi = std::max(hi, v);
              }
              if (nan) lo = hi = std::nanf("");
              s.cross_rows(from, to, px, n, po, logits, threads);
            }
            py::object y = out;
            if (scale) {
              CArray<double> scaled({n, static_cast<py::ssize_t>(D)});
              double* ps = scaled.mutable_data();
              const double* a = scale->data();
              const double* b = shift->data();
              for (py::ssize_t i = 0; i < n; ++i)
                for (int j = 0; j < D; ++j)
                  ps[i * D + j] = static_cast<double>(po[i * D + j]) * a[j] + b[j];
              y = scaled;
            }
            return py::make_tuple(y, lo, hi);
          },
          py::arg("src"), py::arg("dst"), py::arg("x"), py::arg("threads") = 0,
          py::arg("logits") = false, py::arg("scale") = py::none(), py::arg("shift") = py::none(),
          "decode(dst, mean of q(z|x)) for x (N, D_src) of modality src in one call, the numbers "
          "of encode then decode: (y, x_min, x_max), y (N, D_dst) float32, or float64 y * scale + "
          "shift (per column) when both are given; x_min / x_max are the input's extremes, read "
          "in the same pass (NaN when x holds a NaN), for the caller's range checks.")
      .def(
          "elbo",
          [](const Model& s, const std::string& modality, CArray<float> x, int n_samples,
             std::uint64_t seed, int threads) {
            const Modality mod = to_modality(modality);
            py::ssize_t n;
            const int D = s.input_dim(mod);
            const float* px = matrix(x, D, "x", &n);
            CArray<float> out({n});
            float* po = out.mutable_data();
            {
              py::gil_scoped_release nogil;
              s.elbo_rows(mod, px, n, n_samples, seed, po, threads);
            }
            return out;
          },
          py::arg("modality"), py::arg("x"), py::arg("n_samples") = 1, py::arg("seed") = 0,
          py::arg("threads") = 0, "ELBO per row (N,), averaged over n_samples draws.");

  bind::settings_class(
      py::class_<TrainOptions>(
          m, "TrainOptions",
          bind::settings_doc("Loss weights, Adam settings, batch size, threads",
                             "cpp/vae/trainer.hpp")
              .c_str())
          .def_readwrite("w_v", &TrainOptions::w_v)
          .def_readwrite("w_m", &TrainOptions::w_m)
          .def_readwrite("assoc_weight", &TrainOptions::assoc_weight)
          .def_readwrite("kl_weight_v", &TrainOptions::kl_weight_v)
          .def_readwrite("kl_weight_m", &TrainOptions::kl_weight_m)
          .def_property(
              "assoc", [](const TrainOptions& o) { return std::string(to_string(o.assoc)); },
              [](TrainOptions& o, const std::string& s) { o.assoc = parse_assoc(s); },
              "'symmetric' (eq. 5) or 'forward'.")
          .def_readwrite("lr", &TrainOptions::lr)
          .def_readwrite("beta1", &TrainOptions::beta1)
          .def_readwrite("beta2", &TrainOptions::beta2)
          .def_readwrite("eps", &TrainOptions::eps)
          .def_readwrite("batch_size", &TrainOptions::batch_size)
          .def_readwrite("threads", &TrainOptions::threads));

  py::class_<Trainer>(m, "Trainer", R"doc(
Adam training of a Model (keeps the model alive). train_epoch / evaluate take
image rows (N, image_dim) and/or motion rows (N, motion_dim) (either may be
None: a plain VAE of the other) and release the GIL.)doc")
      .def(py::init<Model&, const TrainOptions&>(), py::arg("model"), py::arg("options"),
           py::keep_alive<1, 2>())
      .def_property_readonly("threads", &Trainer::threads)
      .def_property_readonly("step_count", &Trainer::step_count)
      .def("set_lr", &Trainer::set_lr, py::arg("lr"))
      .def(
          "adam_state",
          [](const Trainer& t) {
            const auto& m1 = t.adam_m1();
            const auto& m2 = t.adam_m2();
            CArray<float> a({static_cast<py::ssize_t>(m1.size())}),
                b({static_cast<py::ssize_t>(m2.size())});
            std::memcpy(a.mutable_data(), m1.data(), sizeof(float) * m1.size());
            std::memcpy(b.mutable_data(), m2.data(), sizeof(float) * m2.size());
            py::dict d;
            d["m1"] = a;
            d["m2"] = b;
            d["step"] = t.step_count();
            return d;
          },
          "Copies of the Adam moments (m1, m2: float32, one per parameter) and the step count.")
      .def(
          "set_adam_state",
          [](Trainer& t, const CArray<float>& m1, const CArray<float>& m2, long step) {
            if (m1.ndim() != 1 || m2.ndim() != 1 || m1.size() != m2.size())
              throw py::value_error("set_adam_state: m1 and m2 must be 1-D arrays of one size");
            t.set_adam_state(m1.data(), m2.data(), static_cast<std::size_t>(m1.size()), step);
          },
          py::arg("m1"), py::arg("m2"), py::arg("step"), "Restore a state from adam_state().")
      .def(
          "train_epoch",
          [](Trainer& t, const py::object& images, const py::object& motions, std::uint64_t seed) {
            const Pairs p(t.model(), images, motions, "train_epoch");
            EpochResult r;
            {
              py::gil_scoped_release nogil;
              r = t.train_epoch(p.images, p.motions, p.rows, seed);
            }
            py::dict d = losses_dict(r.losses);
            d["steps"] = r.steps;
            d["finite"] = r.finite;
            d["bad_term"] = r.bad_term;
            d["bad_step"] = r.bad_step;
            return d;
          },
          py::arg("images"), py::arg("motions"), py::arg("seed"),
          "One shuffled epoch; returns mean losses, steps, and whether every loss was finite.")
      .def(
          "evaluate",
          [](Trainer& t, const py::object& images, const py::object& motions, std::uint64_t seed) {
            const Pairs p(t.model(), images, motions, "evaluate");
            Losses l;
            {
              py::gil_scoped_release nogil;
              l = t.evaluate(p.images, p.motions, p.rows, seed);
            }
            return losses_dict(l);
          },
          py::arg("images"), py::arg("motions"), py::arg("seed") = 0,
          "Mean losses without updating (one seeded draw per row).")
      .def(
          "loss_and_grad",
          [](Trainer& t, const py::object& images, const py::object& motions,
             const py::object& eps_v, const py::object& eps_m) {
            const Model& mdl = t.model();
            CArray<float> kv, km, kev, kem;
            py::ssize_t nv = -1, nm = -1, nev = -1, nem = -1;
            const float* pv =
                optional_data(images, mdl.architecture().image_dim, "images", &nv, &kv);
            const float* pm =
                optional_data(motions, mdl.architecture().motion_dim, "motions", &nm, &km);
            const float* pev = optional_data(eps_v, mdl.latent_dim(), "eps_image", &nev, &kev);
            const float* pem = optional_data(eps_m, mdl.latent_dim(), "eps_motion", &nem, &kem);
            const py::ssize_t n = pv ? nv : nm;
            if ((pv && (nev != n)) || (pm && (nm != n || nem != n)))
              throw py::value_error("loss_and_grad: row counts of data and noise differ");
            Losses l;
            {
              py::gil_scoped_release nogil;
              l = t.loss_and_grad(pv, pm, static_cast<int>(n), pev, pem);
            }
            CArray<float> g({static_cast<py::ssize_t>(t.grad().size())});
            std::memcpy(g.mutable_data(), t.grad().data(), sizeof(float) * t.grad().size());
            return py::make_tuple(losses_dict(l), g);
          },
          py::arg("images"), py::arg("motions"), py::arg("eps_image"), py::arg("eps_motion"),
          "Losses and flat gradient (storage order of Model.param_shapes) for one batch with given "
          "noise.");
}
