// Unit tests of the handwriting data engine: UniPen parsing, resampling,
// rendering and the sigma-lognormal model (gradients against finite
// differences, extraction against known parameters).
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "common/error.hpp"
#include "data/render.hpp"
#include "data/sigma_lognormal.hpp"
#include "data/strokes.hpp"
#include "data/unipen.hpp"
#include "harness.hpp"

using namespace assocvae;
using namespace assocvae::data;

ASSOCVAE_TEST(unipen_components_and_segments) {
  const std::string text =
      ".VERSION 1.0\n.COORD X Y\n.PEN_DOWN\n0 0\n1 1\n.PEN_UP\n5 5\n.PEN_UP\n.PEN_DOWN\n2 0\n3 "
      "0\n4 0\n"
      ".SEGMENT CHARACTER 0-2 ? \"a\"\n.SEGMENT CHARACTER 2:1-2:2 OK \"b\"\n";
  UnipenSegments s = parse_unipen_text(text, "mem", "");
  CHECK(s.size() == 2);
  CHECK(s.label[0] == "a" && s.label[1] == "b");
  CHECK(s.seg_stroke[1] == 2);  // pen-up component 1 skipped
  CHECK(s.stroke_point[1] == 2 && s.stroke_point[2] == 5);
  CHECK(s.xy[2 * 5] == 3.0 && s.xy[2 * 6] == 4.0);  // segment b: points 1..2 of component 2
  CHECK(s.line[1] == 14);
}

ASSOCVAE_TEST(unipen_errors) {
  const std::string base = ".COORD X Y\n.PEN_DOWN\n0 0\n1 1\n";
  CHECK_THROWS(parse_unipen_text(base + ".SEGMENT CHARACTER 1 ? \"a\"\n", "m", ""), ParseError);
  CHECK_THROWS(parse_unipen_text(base + ".NOPE\n", "m", ""), ParseError);
  CHECK_THROWS(parse_unipen_text(".COORD X Y\n.PEN_DOWN\n0 0 1\n", "m", ""), ParseError);
  CHECK_THROWS(parse_unipen_text(".INCLUDE none.dat\n", "m", "/nonexistent"), ParseError);
  try {
    parse_unipen_text(base + ".SEGMENT CHARACTER 0:5-0 ? \"a\"\n", "file.dat", "");
    CHECK(false);
  } catch (const ParseError& e) {
    CHECK(e.message().rfind("file.dat:5:", 0) == 0);
  }
}

ASSOCVAE_TEST(resample_line_and_normalise) {
  const double xy[] = {0, 0, 1, 0, 1, 2};  // length 3
  double out[8];
  resample_polyline(xy, 3, 4, out);
  CHECK_NEAR(out[2], 1.0, 1e-12);  // s = 1
  CHECK_NEAR(out[4], 1.0, 1e-12);
  CHECK_NEAR(out[5], 1.0, 1e-12);  // s = 2
  CHECK_NEAR(out[7], 2.0, 1e-12);
  normalize_points(out, 4);
  double mx = 0, r = 0;
  for (int j = 0; j < 4; ++j) {
    mx += out[2 * j];
    r = std::max({r, std::abs(out[2 * j]), std::abs(out[2 * j + 1])});
  }
  CHECK_NEAR(mx, 0.0, 1e-12);
  CHECK_NEAR(r, 1.5, 1e-12);
}

ASSOCVAE_TEST(render_bar_ink) {
  const double xy[] = {0, -1.5, 0, 1.5};
  const std::int64_t sp[] = {0, 2}, it[] = {0, 1};
  RenderOptions o;
  std::vector<float> img(28 * 28);
  render_batch(xy, sp, it, 1, o, img.data(), 1);
  double total = 0;
  for (float v : img) total += v;
  // pen-swept area / crop area * pixels
  const double side = 400 + 12;
  const double expect = (400 * 12 + M_PI * 36) / (side * side) * 28 * 28;
  CHECK_NEAR(total, expect, 0.05 * expect);
}

ASSOCVAE_TEST(lognormal_gradient_matches_finite_differences) {
  Lognormal c{1.3, 0.05, -1.6, 0.27, 0.4, 2.1};
  for (double t : {0.12, 0.2, 0.3, 0.5}) {
    double g[2][6];
    lognormal_velocity_gradient(c, t, g);
    for (int q = 0; q < 6; ++q) {
      Lognormal a = c, b = c;
      const double h = 1e-6;
      reinterpret_cast<double*>(&a)[q] += h;
      reinterpret_cast<double*>(&b)[q] -= h;
      double ax, ay, bx, by;
      sigma_lognormal_velocity(&a, 1, t, ax, ay);
      sigma_lognormal_velocity(&b, 1, t, bx, by);
      CHECK_NEAR(g[0][q], (ax - bx) / (2 * h), 1e-5 * (1 + std::abs(g[0][q])));
      CHECK_NEAR(g[1][q], (ay - by) / (2 * h), 1e-5 * (1 + std::abs(g[1][q])));
    }
  }
}

ASSOCVAE_TEST(lognormal_extraction_recovers_model) {
  std::vector<Lognormal> truth = {{1.2, 0.0, -1.6, 0.25, 0.3, 1.5},
                                  {1.0, 0.15, -1.7, 0.3, 2.0, 3.0}};
  const double rate = 200;
  double t0, t1;
  sigma_lognormal_span(truth.data(), 2, t0, t1);
  const int m = static_cast<int>((t1 - t0) * rate) + 1;
  std::vector<double> xy(2 * m);
  for (int k = 0; k < m; ++k)
    sigma_lognormal_position(truth.data(), 2, t0 + k / rate, xy[2 * k], xy[2 * k + 1]);
  ExtractOptions opt;
  opt.smooth = 0.0;
  ExtractResult r = sigma_lognormal_extract(xy.data(), m, rate, opt);
  CHECK(r.snr_db > 30.0);
  CHECK_NEAR(sigma_lognormal_snr(r.comps.data(), static_cast<int>(r.comps.size()), xy.data(), m,
                                 rate, 0.0),
             r.snr_db, 1e-6);
}

#include <filesystem>

ASSOCVAE_TEST(unipen_real_copy_category_1a) {
  // Runs on the shared copy when present (../shared/data/unipen); else a no-op.
  namespace fs = std::filesystem;
  const fs::path root = fs::path(ASSOCVAE_SOURCE_DIR).parent_path() / "shared" / "data" / "unipen";
  if (!fs::is_directory(root / "data" / "1a")) return;
  std::vector<std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(root / "data" / "1a"))
    if (e.is_regular_file()) files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  UnipenSegments a = parse_unipen_files(files, (root / "include").string(), 2);
  UnipenSegments b = parse_unipen_files(files, (root / "include").string(), 1);
  CHECK(a.size() == 14321);
  CHECK(a.xy == b.xy && a.label == b.label && a.seg_stroke == b.seg_stroke);
}
