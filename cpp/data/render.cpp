#include "data/render.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "common/error.hpp"
#include "common/parallel.hpp"

namespace assocvae::data {

namespace {

// Squared distance from (px, py) to the segment a-b.
inline double seg_dist2(double px, double py, double ax, double ay, double bx, double by) {
  const double vx = bx - ax, vy = by - ay;
  const double wx = px - ax, wy = py - ay;
  const double vv = vx * vx + vy * vy;
  double t = vv > 0.0 ? (wx * vx + wy * vy) / vv : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  const double dx = wx - t * vx, dy = wy - t * vy;
  return dx * dx + dy * dy;
}

void render_one(const double* xy, const std::int64_t* sp, std::int64_t k0, std::int64_t k1,
                const RenderOptions& o, std::vector<float>& grid, float* out) {
  const double ppu = o.canvas / 3.0;
  double lox = INFINITY, loy = INFINITY, hix = -INFINITY, hiy = -INFINITY;
  for (std::int64_t p = sp[k0]; p < sp[k1]; ++p) {
    lox = std::min(lox, xy[2 * p]);
    hix = std::max(hix, xy[2 * p]);
    loy = std::min(loy, xy[2 * p + 1]);
    hiy = std::max(hiy, xy[2 * p + 1]);
  }
  const double r = o.line_width / 2.0;
  const double side = std::max(hix - lox, hiy - loy) * ppu + o.line_width;  // crop side, canvas px
  const int g = o.size * o.supersample;
  const double h = side / g;  // canvas px per sub-sample
  const double cx = 0.5 * (lox + hix), cy = 0.5 * (loy + hiy);
  std::fill(grid.begin(), grid.end(), 0.0f);
  const double reach = r + 0.5 * h;                 // beyond: coverage 0
  const double solid = std::max(r - 0.5 * h, 0.0);  // within: coverage 1
  // Sub-sample (row i, column j) sits at canvas offset ((j + 0.5) h, (i + 0.5) h)
  // from the crop's top-left corner.
  auto to_u = [&](double x) { return (x - cx) * ppu + side / 2.0; };
  auto to_v = [&](double y) { return (cy - y) * ppu + side / 2.0; };
  for (std::int64_t k = k0; k < k1; ++k) {
    const std::int64_t b = sp[k], e = sp[k + 1];
    for (std::int64_t p = b; p < e; ++p) {
      const std::int64_t q = (p + 1 < e) ? p + 1 : p;
      if (q == p && e - b > 1) break;  // last point of a polyline: covered by its segment
      const double ax = to_u(xy[2 * p]), ay = to_v(xy[2 * p + 1]);
      const double bx = to_u(xy[2 * q]), by = to_v(xy[2 * q + 1]);
      const int j0 =
          std::max(0, static_cast<int>(std::floor((std::min(ax, bx) - reach) / h - 0.5)));
      const int j1 =
          std::min(g - 1, static_cast<int>(std::ceil((std::max(ax, bx) + reach) / h - 0.5)));
      const int i0 =
          std::max(0, static_cast<int>(std::floor((std::min(ay, by) - reach) / h - 0.5)));
      const int i1 =
          std::min(g - 1, static_cast<int>(std::ceil((std::max(ay, by) + reach) / h - 0.5)));
      for (int i = i0; i <= i1; ++i) {
        const double py = (i + 0.5) * h;
        float* row = grid.data() + static_cast<std::size_t>(i) * g;
        for (int j = j0; j <= j1; ++j) {
          const double px = (j + 0.5) * h;
          const double d2 = seg_dist2(px, py, ax, ay, bx, by);
          if (d2 >= reach * reach) continue;
          const double c =
              d2 <= solid * solid ? 1.0 : std::clamp((r - std::sqrt(d2)) / h + 0.5, 0.0, 1.0);
          row[j] = std::max(row[j], static_cast<float>(c));
        }
      }
    }
  }
  const int ss = o.supersample;
  const float inv = 1.0f / static_cast<float>(ss * ss);
  for (int i = 0; i < o.size; ++i)
    for (int j = 0; j < o.size; ++j) {
      float acc = 0.0f;
      for (int a = 0; a < ss; ++a) {
        const float* row = grid.data() + static_cast<std::size_t>(i * ss + a) * g + j * ss;
        for (int b = 0; b < ss; ++b) acc += row[b];
      }
      out[i * o.size + j] = std::min(acc * inv, 1.0f);
    }
}

}  // namespace

void render_batch(const double* xy, const std::int64_t* stroke_point,
                  const std::int64_t* item_stroke, std::int64_t count, const RenderOptions& opt,
                  float* out, int threads) {
  ASSOCVAE_CHECK(opt.size >= 1 && opt.size <= 4096, "size must be in [1, 4096], got ", opt.size);
  ASSOCVAE_CHECK(opt.supersample >= 1 && opt.supersample <= 32, "supersample must be in [1, 32]");
  ASSOCVAE_CHECK(opt.canvas > 0 && opt.line_width > 0, "canvas and line_width must be positive");
  for (std::int64_t i = 0; i < count; ++i)
    ASSOCVAE_CHECK(item_stroke[i + 1] > item_stroke[i], "item ", i, " has no stroke");
  const std::size_t g = static_cast<std::size_t>(opt.size) * opt.supersample;
  ThreadPool::shared(threads).parallel_for(count, [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    std::vector<float> grid(g * g);  // one workspace per chunk
    for (std::ptrdiff_t i = b; i < e; ++i)
      render_one(xy, stroke_point, item_stroke[i], item_stroke[i + 1], opt, grid,
                 out + static_cast<std::size_t>(i) * opt.size * opt.size);
  });
}

}  // namespace assocvae::data
