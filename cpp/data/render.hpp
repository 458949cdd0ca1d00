// Thick anti-aliased stroke rendering to small thumbnails.
//
// Geometry (the paper's setup): letter coordinates in [-1.5, 1.5] (y up) map
// to a canvas of `canvas` pixels, so ppu = canvas / 3 pixels per unit; the
// pen is a disc of diameter `line_width` canvas pixels swept along each
// polyline (round caps and joins). The image is cropped to the ink's bounding
// box -- the points' box grown by line_width / 2 on every side -- padded to a
// square around its centre (aspect kept) and reduced to size x size pixels.
//
// Rasterisation: each output pixel is split into ss x ss sub-samples; a
// sub-sample at distance d (canvas pixels) from the nearest segment gets the
// coverage clamp((r - d) / h + 1/2, 0, 1), r = line_width / 2, h the
// sub-sample pitch (a box-filtered edge), and the pixel value is the mean of
// its sub-samples: ink = 1, paper = 0. Only sub-samples within r + h of a
// segment are visited, so the cost is proportional to the inked area.
#pragma once

#include <cstdint>

namespace assocvae::data {

struct RenderOptions {
  int size = 28;             ///< output side in pixels
  double canvas = 400.0;     ///< canvas side in pixels spanning [-1.5, 1.5]
  double line_width = 12.0;  ///< pen diameter in canvas pixels
  int supersample = 3;       ///< sub-samples per output pixel along each axis
};

/// Render item i = strokes item_stroke[i] .. item_stroke[i+1]-1, stroke k =
/// points stroke_point[k] .. stroke_point[k+1]-1 of xy ((P, 2) row-major),
/// into out[i * size * size ...] (float32, row-major image, row 0 on top).
void render_batch(const double* xy, const std::int64_t* stroke_point,
                  const std::int64_t* item_stroke, std::int64_t count, const RenderOptions& opt,
                  float* out, int threads);

}  // namespace assocvae::data
