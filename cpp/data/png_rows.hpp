// The pixel rows of a large PNG picture, unfiltered and reduced as they arrive
// (assocvae.imageio's fast path for photos).
//
// A PNG holds its pixels as one zlib stream of rows, each a filter byte
// (0 none, 1 sub, 2 up, 3 average, 4 Paeth; PNG specification, section 9)
// followed by the row's filtered samples. The Python side inflates the
// stream; this class takes the inflated bytes in pieces of any length, undoes
// each row's filter against the previous row, turns every pixel into grey in
// [0, 1] (0.299 R + 0.587 G + 0.114 B, alpha composited on white, as
// assocvae.imageio does for decoded pictures) and averages `factor` x
// `factor` blocks (the last block of a row or column averages the pixels it
// has). The full-size picture is never held: two rows of bytes and one row of
// sums.
//
// Supported: not interlaced, 8 or 16 bits a sample, 1 (grey), 2 (grey +
// alpha), 3 (RGB) or 4 (RGBA) samples a pixel. Anything else, an unknown
// filter byte or more bytes than the picture holds raises InvalidArgument.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace assocvae::data {

class PngRowReducer {
 public:
  PngRowReducer(int width, int height, int channels, int bit_depth, int factor);

  /// Take the next n inflated bytes (any split of the stream).
  void feed(const std::uint8_t* data, std::size_t n);

  /// Rows of the picture received so far, and whether all have been.
  int rows_done() const { return rows_done_; }
  bool complete() const { return rows_done_ == height_; }

  int out_width() const { return out_width_; }
  int out_height() const { return out_height_; }
  /// (out_height, out_width) grey in [0, 1], row-major; complete rows only until complete().
  const std::vector<float>& result() const { return out_; }

 private:
  void finish_row();
  void flush_block_row();

  int width_, height_, channels_, bit_depth_, factor_;
  int out_width_, out_height_;
  std::size_t stride_;  // bytes of a row without its filter byte
  std::size_t bpp_;     // bytes a pixel (the filters' left neighbour)
  std::vector<std::uint8_t> prev_, cur_;
  std::size_t fill_ = 0;  // bytes of the current row received, filter byte included
  std::uint8_t filter_ = 0;
  int rows_done_ = 0;
  int rows_in_block_ = 0;
  std::vector<float> grey_;   // the current row in grey
  std::vector<double> sums_;  // block sums of the current block row
  std::vector<float> out_;
};

}  // namespace assocvae::data
