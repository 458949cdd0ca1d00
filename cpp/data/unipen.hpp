// UniPen 1.0 reader (Guyon et al., ICPR 1994; format defined in unipen.def).
//
// A UniPen file is a sequence of keyword lines (".KEYWORD args", the dot in
// the first column) each followed by free continuation lines. The pen
// trajectory is a sequence of components: the non-empty .PEN_DOWN and .PEN_UP
// blocks, numbered from 0 in order of appearance (both kinds together), the
// counter reset at the start of each file and at each .START_SET. A block
// holds points of the columns declared by .COORD (at least X and Y; default
// "X Y"), one or more whole points per line.
//
// .SEGMENT <type> <delineation> <quality> "<label>" names a part of the
// trajectory. The delineation is a comma list of items A, A-B, A:M-B:N (and
// the partial forms A:M-B, A-B:N, A:M): component A from point M to
// component B point N, inclusive, 0-based, M defaulting to 0 and N to the last
// point of B. The segment's strokes are the pen-down parts of the delineated
// points (pen-up components inside a range are skipped), in order.
//
// .INCLUDE <name> inlines the file <include_root>/<name> (nested includes
// allowed, depth <= 16), so a segment file that includes a data file refers
// to that file's components. Any malformed input -- a line whose number of
// values is not a multiple of the .COORD width, a missing include, a
// component or point index out of bounds, a segment without pen-down points,
// an undeclared keyword -- raises ParseError "<file>:<line>: <what>".
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace assocvae::data {

/// Labelled segments of one or more UniPen files in one flat layout:
/// segment s has strokes seg_stroke[s] .. seg_stroke[s+1]-1, stroke k has the
/// points stroke_point[k] .. stroke_point[k+1]-1 of xy (x, y interleaved, in
/// device units as written in the file).
struct UnipenSegments {
  std::vector<double> xy;
  std::vector<std::int64_t> stroke_point{0};
  std::vector<std::int64_t> seg_stroke{0};
  std::vector<std::string> label;   ///< unescaped label
  std::vector<std::string> writer;  ///< .WRITER_ID in effect (empty if none)
  std::vector<std::string> kind;    ///< segment type (CHARACTER, WORD, ...)
  std::vector<std::int32_t> file;   ///< index of the segment file in the input list
  std::vector<std::int32_t> line;   ///< 1-based line of the .SEGMENT keyword
  std::vector<double> rate;         ///< .POINTS_PER_SECOND in effect (0 if none)

  std::size_t size() const { return label.size(); }
  void append(const UnipenSegments& other, std::int32_t file_offset);
};

/// Parse one UniPen text (its name is used in error messages) with includes
/// resolved below include_root. Unlabelled segments are skipped.
UnipenSegments parse_unipen_text(const std::string& text, const std::string& name,
                                 const std::string& include_root);

/// Parse a file from disk (see parse_unipen_text).
UnipenSegments parse_unipen_file(const std::string& path, const std::string& include_root);

/// Parse many files on `threads` threads (<= 0: all hardware threads);
/// the result is in input order whatever the thread count. The first error
/// (lowest file index) is rethrown.
UnipenSegments parse_unipen_files(const std::vector<std::string>& paths,
                                  const std::string& include_root, int threads);

}  // namespace assocvae::data
