// Unit tests of the PNG row reducer (data/png_rows.hpp): each filter type
// undone, grey and alpha, block means with partial blocks, any split of the
// input, and what it refuses.
#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "common/error.hpp"
#include "data/png_rows.hpp"
#include "harness.hpp"

using namespace assocvae;
using namespace assocvae::data;

namespace {

// Three rows of four 8-bit grey pixels, and their filtered bytes computed here from them.
const std::uint8_t raw[3][4] = {{10, 20, 30, 250}, {15, 5, 200, 100}, {0, 255, 128, 64}};

std::vector<std::uint8_t> filtered(std::uint8_t f1, std::uint8_t f2) {
  std::vector<std::uint8_t> s;
  // row 0: filter 1 (sub): differences from the left pixel
  s.push_back(1);
  s.push_back(10), s.push_back(10), s.push_back(10), s.push_back(220);
  // row 1: filter f1 against row 0
  s.push_back(f1);
  for (int i = 0; i < 4; ++i) {
    const int left = i ? raw[1][i - 1] : 0, up = raw[0][i], ul = i ? raw[0][i - 1] : 0;
    int pred = 0;
    if (f1 == 2) pred = up;
    if (f1 == 3) pred = (left + up) / 2;
    if (f1 == 4) {
      const int p = left + up - ul, pa = std::abs(p - left), pb = std::abs(p - up),
                pc = std::abs(p - ul);
      pred = (pa <= pb && pa <= pc) ? left : (pb <= pc ? up : ul);
    }
    s.push_back(static_cast<std::uint8_t>(raw[1][i] - pred));
  }
  // row 2: filter f2 (0: none)
  s.push_back(f2);
  for (int i = 0; i < 4; ++i) s.push_back(raw[2][i]);
  return s;
}

}  // namespace

ASSOCVAE_TEST(png_rows_undo_every_filter) {
  for (std::uint8_t f1 : {2, 3, 4}) {
    const auto s = filtered(f1, 0);
    PngRowReducer r(4, 3, 1, 8, 1);
    r.feed(s.data(), s.size());
    CHECK(r.complete());
    const auto& out = r.result();
    CHECK(out.size() == 12u);
    for (int y = 0; y < 3; ++y)
      for (int x = 0; x < 4; ++x) CHECK_NEAR(out[4 * y + x], raw[y][x] / 255.0, 1e-6);
  }
}

ASSOCVAE_TEST(png_rows_average_blocks_and_take_any_split) {
  const auto s = filtered(4, 0);
  PngRowReducer whole(4, 3, 1, 8, 3);  // blocks 3x3 and a partial 1x3 column, then 3x1, 1x1
  whole.feed(s.data(), s.size());
  const auto& out = whole.result();
  CHECK(whole.out_width() == 2 && whole.out_height() == 1);
  CHECK(out.size() == 2u);
  double block = 0;
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 3; ++x) block += raw[y][x] / 255.0;
  CHECK_NEAR(out[0], block / 9, 1e-6);
  CHECK_NEAR(out[1], (raw[0][3] + raw[1][3] + raw[2][3]) / (3 * 255.0), 1e-6);
  for (std::size_t step : {1u, 2u, 7u}) {
    PngRowReducer r(4, 3, 1, 8, 3);
    for (std::size_t i = 0; i < s.size(); i += step)
      r.feed(s.data() + i, std::min(step, s.size() - i));
    CHECK(r.complete() && r.result() == out);
  }
}

ASSOCVAE_TEST(png_rows_grey_alpha_and_colour) {
  // one RGBA pixel, 16 bits: red at half opacity on white; one grey + alpha pixel, 8 bits
  const std::vector<std::uint8_t> rgba = {0, 0xFF, 0xFF, 0, 0, 0, 0, 0x80, 0x00};
  PngRowReducer c(1, 1, 4, 16, 1);
  c.feed(rgba.data(), rgba.size());
  const double a = 0x8000 / 65535.0;
  CHECK_NEAR(c.result()[0], 0.299 * a + (1 - a), 1e-6);
  const std::vector<std::uint8_t> ga = {0, 0, 51};
  PngRowReducer g(1, 1, 2, 8, 1);
  g.feed(ga.data(), ga.size());
  CHECK_NEAR(g.result()[0], 1.0 - 51 / 255.0, 1e-6);
}

ASSOCVAE_TEST(png_rows_refuse_bad_filters_extra_data_and_settings) {
  PngRowReducer r(2, 1, 1, 8, 1);
  const std::uint8_t bad[] = {9, 0, 0};
  CHECK_THROWS(r.feed(bad, 3), InvalidArgument);
  PngRowReducer one(2, 1, 1, 8, 1);
  const std::uint8_t extra[] = {0, 1, 2, 0};
  CHECK_THROWS(one.feed(extra, 4), InvalidArgument);
  CHECK_THROWS(PngRowReducer(0, 1, 1, 8, 1), InvalidArgument);
  CHECK_THROWS(PngRowReducer(1, 1, 5, 8, 1), InvalidArgument);
  CHECK_THROWS(PngRowReducer(1, 1, 1, 4, 1), InvalidArgument);
  CHECK_THROWS(PngRowReducer(1, 1, 1, 8, 0), InvalidArgument);
}
