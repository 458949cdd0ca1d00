// Unit tests of the pen-path fit to an image's ink (data/trace.hpp): a path
// pulled onto a drawn stroke, masks, blank images and the cost.
#include <cmath>
#include <vector>

#include "common/error.hpp"
#include "data/trace.hpp"
#include "harness.hpp"

using namespace assocvae;
using namespace assocvae::data;

namespace {

// A 28x28 image with a horizontal stroke on row `row`, columns 4..23.
std::vector<float> stroke_image(int row) {
  std::vector<float> img(28 * 28, 0.0f);
  for (int c = 4; c < 24; ++c) img[row * 28 + c] = 1.0f;
  return img;
}

// A straight path of n points from (x0, y) to (x1, y).
std::vector<double> line(int n, double x0, double x1, double y) {
  std::vector<double> p(2 * n);
  for (int i = 0; i < n; ++i) p[2 * i] = x0 + (x1 - x0) * i / (n - 1), p[2 * i + 1] = y;
  return p;
}

}  // namespace

ASSOCVAE_TEST(trace_moves_a_path_onto_the_stroke) {
  const auto img = stroke_image(14);  // ink centres at y = 14.5, x = 4.5 .. 23.5
  const int n = 50;
  auto start = line(n, 6.0, 21.0, 12.0);  // 2.5 pixels above, too short
  std::vector<double> out(2 * n);
  TraceOptions opt;
  fit_path_batch(img.data(), nullptr, start.data(), 1, 28, n, opt, out.data(), 1);
  double worst = 0;
  for (int i = 0; i < n; ++i) worst = std::max(worst, std::abs(out[2 * i + 1] - 14.5));
  CHECK(worst < 0.3);
  CHECK(out[0] < 6.0 && out[2 * (n - 1)] > 21.0);  // stretched toward the stroke's ends
  CHECK(out[0] < out[2 * (n - 1)]);                // the start path's direction kept
  std::vector<double> cost(2);
  std::vector<float> two(img);
  two.insert(two.end(), img.begin(), img.end());
  std::vector<double> paths(start);
  paths.insert(paths.end(), out.begin(), out.end());
  path_ink_cost_batch(two.data(), nullptr, paths.data(), 2, 28, n, opt.threshold, cost.data(), 2);
  CHECK(cost[1] < 0.5 * cost[0]);
}

ASSOCVAE_TEST(trace_masks_and_blank_images) {
  const auto img = stroke_image(14);
  const int n = 40;
  auto start = line(n, 4.5, 23.5, 12.0);
  std::vector<float> mask(28 * 28, 1.0f);
  for (int r = 0; r < 28; ++r)
    for (int c = 14; c < 28; ++c) mask[r * 28 + c] = 0.0f;  // the right half hidden
  std::vector<double> out(2 * n);
  TraceOptions opt;
  fit_path_batch(img.data(), mask.data(), start.data(), 1, 28, n, opt, out.data(), 1);
  CHECK(std::abs(out[1] - 14.5) < 0.3);  // the visible end is on the ink
  // a blank image returns the start path
  std::vector<float> blank(28 * 28, 0.0f);
  fit_path_batch(blank.data(), nullptr, start.data(), 1, 28, n, opt, out.data(), 1);
  for (int k = 0; k < 2 * n; ++k) CHECK(out[k] == start[k]);
  std::vector<double> c(1);
  path_ink_cost_batch(blank.data(), nullptr, start.data(), 1, 28, n, opt.threshold, c.data(), 1);
  CHECK_NEAR(c[0], 28 * std::sqrt(2.0), 1e-12);
  opt.radius = 0.0;
  CHECK_THROWS(fit_path_batch(img.data(), nullptr, start.data(), 1, 28, n, opt, out.data(), 1),
               InvalidArgument);
}
