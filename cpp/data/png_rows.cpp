#include "data/png_rows.hpp"

#include <algorithm>
#include <cstdlib>
#include <cstring>

#include "common/error.hpp"

namespace assocvae::data {

PngRowReducer::PngRowReducer(int width, int height, int channels, int bit_depth, int factor)
    : width_(width), height_(height), channels_(channels), bit_depth_(bit_depth), factor_(factor) {
  ASSOCVAE_CHECK(width > 0 && height > 0, "png: width and height must be positive, got ", width,
                 " x ", height);
  ASSOCVAE_CHECK(channels >= 1 && channels <= 4, "png: 1 to 4 samples a pixel supported, got ",
                 channels);
  ASSOCVAE_CHECK(bit_depth == 8 || bit_depth == 16, "png: 8 or 16 bits a sample supported, got ",
                 bit_depth);
  ASSOCVAE_CHECK(factor >= 1 && factor <= 64, "png: factor must be 1..64, got ", factor);
  out_width_ = (width + factor - 1) / factor;
  out_height_ = (height + factor - 1) / factor;
  bpp_ = static_cast<std::size_t>(channels) * static_cast<std::size_t>(bit_depth / 8);
  stride_ = bpp_ * static_cast<std::size_t>(width);
  prev_.assign(stride_, 0);
  cur_.assign(stride_, 0);
  sums_.assign(static_cast<std::size_t>(out_width_), 0.0);
  out_.reserve(static_cast<std::size_t>(out_width_) * static_cast<std::size_t>(out_height_));
}

void PngRowReducer::feed(const std::uint8_t* data, std::size_t n) {
  while (n > 0) {
    ASSOCVAE_CHECK(rows_done_ < height_, "png: more image data than ", height_, " rows of ", width_,
                   " pixels");
    if (fill_ == 0) {
      filter_ = *data++;
      --n;
      ASSOCVAE_CHECK(filter_ <= 4, "png: row ", rows_done_, " has the unknown filter type ",
                     static_cast<int>(filter_));
      fill_ = 1;
      continue;
    }
    const std::size_t take = std::min(n, stride_ + 1 - fill_);
    std::memcpy(cur_.data() + (fill_ - 1), data, take);
    data += take;
    n -= take;
    fill_ += take;
    if (fill_ == stride_ + 1) {
      finish_row();
      fill_ = 0;
    }
  }
}

namespace {

inline int paeth(int a, int b, int c) {
  const int p = a + b - c;
  const int pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  return (pa <= pb && pa <= pc) ? a : (pb <= pc ? b : c);
}

// One row's filter undone in place against the row above; the left neighbours of the filters
// that need them are kept in registers (Bpp is the pixel's size in bytes).
template <std::size_t Bpp>
void unfilter(std::uint8_t filter, std::uint8_t* x, const std::uint8_t* up, std::size_t n) {
  std::uint8_t left[Bpp];
  switch (filter) {
    case 1:
      for (std::size_t j = 0; j < Bpp; ++j) left[j] = x[j];
      for (std::size_t i = Bpp; i < n; i += Bpp)
        for (std::size_t j = 0; j < Bpp; ++j)
          left[j] = x[i + j] = static_cast<std::uint8_t>(x[i + j] + left[j]);
      break;
    case 2:
      for (std::size_t i = 0; i < n; ++i) x[i] = static_cast<std::uint8_t>(x[i] + up[i]);
      break;
    case 3:
      for (std::size_t j = 0; j < Bpp; ++j)
        left[j] = x[j] = static_cast<std::uint8_t>(x[j] + (up[j] >> 1));
      for (std::size_t i = Bpp; i < n; i += Bpp)
        for (std::size_t j = 0; j < Bpp; ++j)
          left[j] = x[i + j] = static_cast<std::uint8_t>(x[i + j] + ((left[j] + up[i + j]) >> 1));
      break;
    case 4:
      for (std::size_t j = 0; j < Bpp; ++j)
        left[j] = x[j] = static_cast<std::uint8_t>(x[j] + up[j]);
      for (std::size_t i = Bpp; i < n; i += Bpp)
        for (std::size_t j = 0; j < Bpp; ++j)
          left[j] = x[i + j] =
              static_cast<std::uint8_t>(x[i + j] + paeth(left[j], up[i + j], up[i + j - Bpp]));
      break;
    default:
      break;
  }
}

void unfilter_row(std::uint8_t filter, std::uint8_t* x, const std::uint8_t* up, std::size_t n,
                  std::size_t bpp) {
  switch (bpp) {
    case 1:
      unfilter<1>(filter, x, up, n);
      break;
    case 2:
      unfilter<2>(filter, x, up, n);
      break;
    case 3:
      unfilter<3>(filter, x, up, n);
      break;
    case 4:
      unfilter<4>(filter, x, up, n);
      break;
    case 6:
      unfilter<6>(filter, x, up, n);
      break;
    default:
      unfilter<8>(filter, x, up, n);
      break;
  }
}

// Grey of a pixel times `Scale` (8-bit samples: exact integers; weights 299, 587, 114 per mille,
// alpha on white); 16-bit samples in [0, 1] as doubles.
template <int Channels>
inline std::uint32_t grey8(const std::uint8_t* p) {
  std::uint32_t v;
  if constexpr (Channels <= 2)
    v = 1000u * p[0];
  else
    v = 299u * p[0] + 587u * p[1] + 114u * p[2];
  if constexpr (Channels == 2 || Channels == 4) {
    const std::uint32_t a = p[Channels - 1];
    v = v * a + 255000u * (255u - a);
  }
  return v;
}

template <int Channels>
inline double grey16(const std::uint8_t* p) {
  auto s = [p](int k) { return ((static_cast<unsigned>(p[2 * k]) << 8) | p[2 * k + 1]) / 65535.0; };
  double v = Channels <= 2 ? s(0) : 0.299 * s(0) + 0.587 * s(1) + 0.114 * s(2);
  if constexpr (Channels == 2 || Channels == 4) {
    const double a = s(Channels - 1);
    v = v * a + (1.0 - a);
  }
  return v;
}

// Adds one row's grey to the block sums (in [0, 1] units).
template <int Channels, bool Wide>
void add_row(const std::uint8_t* x, int width, int factor, double* sums) {
  constexpr std::size_t bytes = Wide ? 2 * Channels : Channels;
  constexpr double scale8 =
      (Channels == 2 || Channels == 4) ? 1.0 / (255000.0 * 255.0) : 1.0 / 255000.0;
  for (int x0 = 0, b = 0; x0 < width; x0 += factor, ++b) {
    const int x1 = std::min(width, x0 + factor);
    if constexpr (Wide) {
      double s = 0.0;
      for (int i = x0; i < x1; ++i) s += grey16<Channels>(x + static_cast<std::size_t>(i) * bytes);
      sums[b] += s;
    } else {
      std::uint64_t s = 0;
      for (int i = x0; i < x1; ++i) s += grey8<Channels>(x + static_cast<std::size_t>(i) * bytes);
      sums[b] += static_cast<double>(s) * scale8;
    }
  }
}

}  // namespace

void PngRowReducer::finish_row() {
  unfilter_row(filter_, cur_.data(), prev_.data(), stride_, bpp_);
  const std::uint8_t* x = cur_.data();
  double* s = sums_.data();
  switch (channels_ * 2 + (bit_depth_ == 16 ? 1 : 0)) {
    case 2:
      add_row<1, false>(x, width_, factor_, s);
      break;
    case 3:
      add_row<1, true>(x, width_, factor_, s);
      break;
    case 4:
      add_row<2, false>(x, width_, factor_, s);
      break;
    case 5:
      add_row<2, true>(x, width_, factor_, s);
      break;
    case 6:
      add_row<3, false>(x, width_, factor_, s);
      break;
    case 7:
      add_row<3, true>(x, width_, factor_, s);
      break;
    case 8:
      add_row<4, false>(x, width_, factor_, s);
      break;
    default:
      add_row<4, true>(x, width_, factor_, s);
      break;
  }
  std::swap(prev_, cur_);
  ++rows_done_;
  ++rows_in_block_;
  if (rows_in_block_ == factor_ || rows_done_ == height_) flush_block_row();
}

void PngRowReducer::flush_block_row() {
  for (int b = 0; b < out_width_; ++b) {
    const int cols = std::min(width_, (b + 1) * factor_) - b * factor_;
    auto& s = sums_[static_cast<std::size_t>(b)];
    out_.push_back(static_cast<float>(s / (static_cast<double>(cols) * rows_in_block_)));
    s = 0.0;
  }
  rows_in_block_ = 0;
}

}  // namespace assocvae::data
