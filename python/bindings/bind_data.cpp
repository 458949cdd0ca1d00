// assocvae._core.data: UniPen parsing, stroke resampling, rendering, the pen
// path's fit to an image's ink, sigma-lognormal synthesis and extraction.
#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "data/png_rows.hpp"
#include "data/render.hpp"
#include "data/sigma_lognormal.hpp"
#include "data/strokes.hpp"
#include "data/trace.hpp"
#include "data/unipen.hpp"
#include "registry.hpp"

namespace py = pybind11;
using assocvae::bind::CArray;

namespace {

// Hand a vector to numpy without copying.
template <typename T>
py::array_t<T> to_numpy(std::vector<T>&& v, std::vector<py::ssize_t> shape) {
  auto* heap = new std::vector<T>(std::move(v));
  py::capsule owner(heap, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array_t<T>(shape, heap->data(), owner);
}

// The checks shared by fit_path and path_ink_cost: square images (N, side * side), paths
// (N, T >= min_points, 2), masks None or the images' shape. Returns the side and the masks' data.
std::pair<int, const float*> image_paths_args(const CArray<float>& images,
                                              const CArray<double>& paths,
                                              const std::optional<CArray<float>>& masks,
                                              py::ssize_t min_points, const char* name) {
  assocvae::bind::check_ndim(images, 2, "images");
  assocvae::bind::check_ndim(paths, 3, name);
  assocvae::bind::check_dim(paths, 0, images.shape(0), name);
  assocvae::bind::check_dim(paths, 2, 2, name);
  const auto side = static_cast<int>(std::lround(std::sqrt(static_cast<double>(images.shape(1)))));
  if (side < 1 || static_cast<py::ssize_t>(side) * side != images.shape(1))
    throw py::value_error("images: expected square images (N, side * side)");
  if (paths.shape(1) < min_points)
    throw py::value_error(std::string(name) + ": need at least " + std::to_string(min_points) +
                          " points a path");
  if (!masks) return {side, nullptr};
  assocvae::bind::check_ndim(*masks, 2, "masks");
  assocvae::bind::check_dim(*masks, 0, images.shape(0), "masks");
  assocvae::bind::check_dim(*masks, 1, images.shape(1), "masks");
  return {side, masks->data()};
}

py::dict segments_to_dict(assocvae::data::UnipenSegments&& s) {
  py::dict d;
  const auto npts = static_cast<py::ssize_t>(s.xy.size() / 2);
  const auto nstr = static_cast<py::ssize_t>(s.stroke_point.size());
  const auto nseg = static_cast<py::ssize_t>(s.seg_stroke.size());
  py::list label, writer, kind;
  for (std::size_t i = 0; i < s.size(); ++i) {
    label.append(py::bytes(s.label[i]));
    writer.append(py::bytes(s.writer[i]));
    kind.append(py::bytes(s.kind[i]));
  }
  d["xy"] = to_numpy(std::move(s.xy), {npts, 2});
  d["stroke_point"] = to_numpy(std::move(s.stroke_point), {nstr});
  d["seg_stroke"] = to_numpy(std::move(s.seg_stroke), {nseg});
  d["file"] = to_numpy(std::move(s.file), {static_cast<py::ssize_t>(s.size())});
  d["line"] = to_numpy(std::move(s.line), {static_cast<py::ssize_t>(s.size())});
  d["rate"] = to_numpy(std::move(s.rate), {static_cast<py::ssize_t>(s.size())});
  d["label"] = label;
  d["writer"] = writer;
  d["kind"] = kind;
  return d;
}

void check_offsets(const CArray<std::int64_t>& offsets, py::ssize_t npts, const char* name) {
  assocvae::bind::check_ndim(offsets, 1, name);
  if (offsets.shape(0) < 1)
    throw py::value_error(std::string(name) + ": expected shape (N+1,), got (0,)");
  const auto* o = offsets.data();
  if (o[0] != 0) throw py::value_error(std::string(name) + ": must start at 0");
  for (py::ssize_t i = 0; i + 1 < offsets.shape(0); ++i)
    if (o[i + 1] <= o[i])
      throw py::value_error(std::string(name) + ": must increase strictly (empty polyline " +
                            std::to_string(i) + ")");
  if (o[offsets.shape(0) - 1] != npts)
    throw py::value_error(std::string(name) + ": must end at the number of points " +
                          std::to_string(npts));
}

}  // namespace

ASSOCVAE_BIND(data, m) {
  m.doc() = "Handwriting data engine: UniPen parsing, resampling, sigma-lognormal model";

  m.def(
      "parse_unipen_files",
      [](const std::vector<std::string>& paths, const std::string& include_root, int threads) {
        assocvae::data::UnipenSegments s;
        {
          py::gil_scoped_release release;
          s = assocvae::data::parse_unipen_files(paths, include_root, threads);
        }
        return segments_to_dict(std::move(s));
      },
      py::arg("paths"), py::arg("include_root"), py::arg("threads") = 0,
      "Parse UniPen segment files (includes below include_root) on `threads` threads.\n"
      "Returns a dict: xy (P, 2) float64, stroke_point (S+1,), seg_stroke (N+1,) int64,\n"
      "file, line (N,) int32, rate (N,) float64, label/writer/kind lists of bytes.");

  m.def(
      "parse_unipen_text",
      [](const py::bytes& text, const std::string& name, const std::string& include_root) {
        std::string t = text;
        assocvae::data::UnipenSegments s;
        {
          py::gil_scoped_release release;
          s = assocvae::data::parse_unipen_text(t, name, include_root);
        }
        return segments_to_dict(std::move(s));
      },
      py::arg("text"), py::arg("name"), py::arg("include_root"),
      "Parse one UniPen text given as bytes (see parse_unipen_files).");

  m.def(
      "resample",
      [](const CArray<double>& xy, const CArray<std::int64_t>& offsets, int n, bool normalize,
         int threads) {
        assocvae::bind::check_ndim(xy, 2, "xy");
        assocvae::bind::check_dim(xy, 1, 2, "xy");
        check_offsets(offsets, xy.shape(0), "offsets");
        if (n < 2) throw py::value_error("n_points: must be >= 2");
        const py::ssize_t count = offsets.shape(0) - 1;
        py::array_t<double> out({count, static_cast<py::ssize_t>(n), py::ssize_t(2)});
        double* o = out.mutable_data();
        {
          py::gil_scoped_release release;
          assocvae::data::resample_batch(xy.data(), xy.shape(0), offsets.data(), count, n,
                                         normalize, o, threads);
        }
        return out;
      },
      py::arg("xy"), py::arg("offsets"), py::arg("n_points") = 100, py::arg("normalize") = true,
      py::arg("threads") = 0,
      "Resample polylines (xy (P, 2), offsets (N+1,)) to n points by arc length -> (N, n, 2);\n"
      "normalize centres on the mean and scales into [-1.5, 1.5] keeping aspect.");

  m.def(
      "render",
      [](const CArray<double>& xy, const CArray<std::int64_t>& stroke_point,
         const CArray<std::int64_t>& item_stroke, int size, double canvas, double line_width,
         int supersample, int threads) {
        assocvae::bind::check_ndim(xy, 2, "xy");
        assocvae::bind::check_dim(xy, 1, 2, "xy");
        check_offsets(stroke_point, xy.shape(0), "stroke_point");
        check_offsets(item_stroke, stroke_point.shape(0) - 1, "item_stroke");
        if (size < 1 || size > 4096) throw py::value_error("size: must be in [1, 4096]");
        if (supersample < 1 || supersample > 32)
          throw py::value_error("supersample: must be in [1, 32]");
        if (!(canvas > 0) || !(line_width > 0))
          throw py::value_error("canvas, line_width: must be positive");
        const py::ssize_t count = item_stroke.shape(0) - 1;
        py::array_t<float> out({count, static_cast<py::ssize_t>(size) * size});
        float* o = out.mutable_data();
        assocvae::data::RenderOptions opt;
        opt.size = size;
        opt.canvas = canvas;
        opt.line_width = line_width;
        opt.supersample = supersample;
        {
          py::gil_scoped_release release;
          assocvae::data::render_batch(xy.data(), stroke_point.data(), item_stroke.data(), count,
                                       opt, o, threads);
        }
        return out;
      },
      py::arg("xy"), py::arg("stroke_point"), py::arg("item_stroke"), py::arg("size") = 28,
      py::arg("canvas") = 400.0, py::arg("line_width") = 12.0, py::arg("supersample") = 3,
      py::arg("threads") = 0,
      "Render items (strokes item_stroke[i]..item_stroke[i+1]-1, points stroke_point[k]..) as\n"
      "thick anti-aliased lines cropped to their bounding box -> (N, size*size) float32 in [0, "
      "1].");

  m.def(
      "fit_path",
      [](const CArray<float>& images, const CArray<double>& start,
         const std::optional<CArray<float>>& masks, int iterations, double radius, double coverage,
         double smooth, double prior, double threshold, int threads) {
        const auto [side, mk] = image_paths_args(images, start, masks, 3, "start");
        assocvae::data::TraceOptions opt;
        opt.iterations = iterations;
        opt.radius = radius;
        opt.coverage = coverage;
        opt.smooth = smooth;
        opt.prior = prior;
        opt.threshold = threshold;
        const py::ssize_t n = images.shape(0), t = start.shape(1);
        py::array_t<double> out({n, t, static_cast<py::ssize_t>(2)});
        double* o = out.mutable_data();
        {
          py::gil_scoped_release release;
          assocvae::data::fit_path_batch(images.data(), mk, start.data(), n, side,
                                         static_cast<int>(t), opt, o, threads);
        }
        return out;
      },
      py::arg("images"), py::arg("start"), py::arg("masks") = py::none(),
      py::arg("iterations") = 30, py::arg("radius") = 0.8, py::arg("coverage") = 1.0,
      py::arg("smooth") = 2.5, py::arg("prior") = 0.01, py::arg("threshold") = 0.15,
      py::arg("threads") = 0,
      "Move start paths (N, T, 2) (pixels, equal arc-length steps) onto the ink of square images\n"
      "(N, side*side) float32 -> (N, T, 2); masks (1 = visible) or None (data/trace.hpp).");

  m.def(
      "path_ink_cost",
      [](const CArray<float>& images, const CArray<double>& paths,
         const std::optional<CArray<float>>& masks, double threshold, int threads) {
        const auto [side, mk] = image_paths_args(images, paths, masks, 1, "paths");
        const py::ssize_t n = images.shape(0);
        py::array_t<double> out(n);
        double* o = out.mutable_data();
        {
          py::gil_scoped_release release;
          assocvae::data::path_ink_cost_batch(images.data(), mk, paths.data(), n, side,
                                              static_cast<int>(paths.shape(1)), threshold, o,
                                              threads);
        }
        return out;
      },
      py::arg("images"), py::arg("paths"), py::arg("masks") = py::none(),
      py::arg("threshold") = 0.15, py::arg("threads") = 0,
      "Symmetric weighted Chamfer distance (pixels) between paths (N, T, 2) and the ink of square\n"
      "images (N, side*side) float32 -> (N,); masks (1 = visible) or None (data/trace.hpp).");

  py::class_<assocvae::data::PngRowReducer>(
      m, "PngRowReducer",
      "The inflated pixel rows of a PNG picture, unfiltered, turned grey and averaged in factor x\n"
      "factor blocks as they arrive (data/png_rows.hpp); feed() releases the GIL.")
      .def(py::init<int, int, int, int, int>(), py::arg("width"), py::arg("height"),
           py::arg("channels"), py::arg("bit_depth"), py::arg("factor"))
      .def(
          "feed",
          [](assocvae::data::PngRowReducer& self, const py::buffer& data) {
            const py::buffer_info info = data.request();
            if (info.ndim != 1 || info.itemsize != 1 || (info.ndim == 1 && info.strides[0] != 1))
              throw py::value_error("data: expected contiguous bytes");
            const auto* p = static_cast<const std::uint8_t*>(info.ptr);
            const auto n = static_cast<std::size_t>(info.size);
            py::gil_scoped_release release;
            self.feed(p, n);
          },
          py::arg("data"), "Take the next inflated bytes of the image data (any split).")
      .def_property_readonly("rows_done", &assocvae::data::PngRowReducer::rows_done)
      .def_property_readonly("complete", &assocvae::data::PngRowReducer::complete)
      .def(
          "result",
          [](const assocvae::data::PngRowReducer& self) {
            const auto& r = self.result();
            const py::ssize_t w = self.out_width();
            py::array_t<float> out({static_cast<py::ssize_t>(r.size()) / w, w});
            std::copy(r.begin(), r.end(), out.mutable_data());
            return out;
          },
          "The reduced grey picture (rows received so far) as (rows, out_width) float32.");

  m.def(
      "sl_synthesize",
      [](const CArray<double>& params, const CArray<std::int64_t>& offsets, int n, int threads,
         const std::optional<CArray<double>>& windows) {
        assocvae::bind::check_ndim(params, 2, "params");
        assocvae::bind::check_dim(params, 1, 6, "params");
        check_offsets(offsets, params.shape(0), "offsets");
        if (n < 2) throw py::value_error("n_times: must be >= 2");
        const py::ssize_t count = offsets.shape(0) - 1;
        const double* win = nullptr;
        if (windows) {
          assocvae::bind::check_ndim(*windows, 2, "windows");
          assocvae::bind::check_dim(*windows, 0, count, "windows");
          assocvae::bind::check_dim(*windows, 1, 2, "windows");
          win = windows->data();
        }
        py::array_t<double> out({count, static_cast<py::ssize_t>(n), py::ssize_t(2)});
        double* o = out.mutable_data();
        {
          py::gil_scoped_release release;
          assocvae::data::sigma_lognormal_synthesize(
              reinterpret_cast<const assocvae::data::Lognormal*>(params.data()), offsets.data(),
              count, n, o, threads, win);
        }
        return out;
      },
      py::arg("params"), py::arg("offsets"), py::arg("n_times") = 200, py::arg("threads") = 0,
      py::arg("windows") = py::none(),
      "Pen positions of sigma-lognormal strokes: params (M, 6) rows (D, t0, mu, sigma, theta_s, "
      "theta_e),\n"
      "item i = rows offsets[i]..offsets[i+1]-1 -> (N, n_times, 2) at equal times over each span\n"
      "(or over windows (N, 2) = (t_begin, t_end)).");

  m.def(
      "sl_velocity",
      [](const CArray<double>& params, const CArray<double>& t) {
        assocvae::bind::check_ndim(params, 2, "params");
        assocvae::bind::check_dim(params, 1, 6, "params");
        assocvae::bind::check_ndim(t, 1, "t");
        py::array_t<double> out({t.shape(0), py::ssize_t(2)});
        double* o = out.mutable_data();
        const auto* c = reinterpret_cast<const assocvae::data::Lognormal*>(params.data());
        for (py::ssize_t k = 0; k < t.shape(0); ++k)
          assocvae::data::sigma_lognormal_velocity(c, static_cast<int>(params.shape(0)),
                                                   t.data()[k], o[2 * k], o[2 * k + 1]);
        return out;
      },
      py::arg("params"), py::arg("t"),
      "Velocity (T, 2) of one sigma-lognormal stroke at times t (T,).");

  m.def(
      "sl_extract",
      [](const CArray<double>& xy, const CArray<std::int64_t>& offsets, const CArray<double>& rates,
         double target_snr_db, int max_components, int max_iterations, double smooth, int threads) {
        assocvae::bind::check_ndim(xy, 2, "xy");
        assocvae::bind::check_dim(xy, 1, 2, "xy");
        check_offsets(offsets, xy.shape(0), "offsets");
        assocvae::bind::check_ndim(rates, 1, "rates");
        const py::ssize_t count = offsets.shape(0) - 1;
        assocvae::bind::check_dim(rates, 0, count, "rates");
        if (max_components < 1 || max_components > 64)
          throw py::value_error("max_components: must be in [1, 64]");
        if (max_iterations < 1) throw py::value_error("max_iterations: must be >= 1");
        if (!(smooth >= 0)) throw py::value_error("smooth: must be >= 0");
        assocvae::data::ExtractOptions opt;
        opt.target_snr_db = target_snr_db;
        opt.max_components = max_components;
        opt.max_iterations = max_iterations;
        opt.smooth = smooth;
        std::vector<assocvae::data::ExtractResult> res;
        {
          py::gil_scoped_release release;
          res = assocvae::data::sigma_lognormal_extract_batch(xy.data(), offsets.data(),
                                                              rates.data(), count, opt, threads);
        }
        std::vector<std::int64_t> off{0};
        std::vector<double> params, snr;
        for (auto& r : res) {
          for (auto& c : r.comps)
            params.insert(params.end(), {c.D, c.t0, c.mu, c.sigma, c.theta_s, c.theta_e});
          off.push_back(off.back() + static_cast<std::int64_t>(r.comps.size()));
          snr.push_back(r.snr_db);
        }
        const auto M = static_cast<py::ssize_t>(params.size() / 6);
        return py::make_tuple(to_numpy(std::move(params), {M, 6}),
                              to_numpy(std::move(off), {count + 1}),
                              to_numpy(std::move(snr), {count}));
      },
      py::arg("xy"), py::arg("offsets"), py::arg("rates"), py::arg("target_snr_db") = 20.0,
      py::arg("max_components") = 16, py::arg("max_iterations") = 60, py::arg("smooth") = 1.0,
      py::arg("threads") = 0,
      "Fit sigma-lognormal components to strokes (xy (P, 2), offsets (N+1,), rates (N,) Hz)\n"
      "-> (params (M, 6), component offsets (N+1,), velocity SNR in dB (N,)).");

  m.def(
      "stroke_velocity",
      [](const CArray<double>& xy, double rate, double smooth) {
        assocvae::bind::check_ndim(xy, 2, "xy");
        assocvae::bind::check_dim(xy, 1, 2, "xy");
        if (xy.shape(0) < 2) throw py::value_error("xy: needs at least 2 points");
        if (!(rate > 0)) throw py::value_error("rate: must be positive");
        py::array_t<double> out({xy.shape(0), py::ssize_t(2)});
        assocvae::data::stroke_velocity(xy.data(), static_cast<int>(xy.shape(0)), rate, smooth,
                                        out.mutable_data());
        return out;
      },
      py::arg("xy"), py::arg("rate"), py::arg("smooth") = 1.0,
      "Smoothed central-difference velocity (m, 2) of a stroke sampled at `rate` Hz.");
}
