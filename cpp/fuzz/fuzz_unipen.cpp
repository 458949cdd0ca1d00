// libFuzzer target: the UniPen text parser (assocvae::data::parse_unipen_text).
//
// Any input must either parse into a well-formed UnipenSegments or raise
// assocvae::InvalidArgument (ParseError); every other outcome -- another
// exception type, a sanitizer report, an inconsistent result -- is a bug.
// Includes are resolved below a fixed empty folder, so an .INCLUDE in the
// input can only fail ("missing include"), never read the machine's files.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "common/error.hpp"
#include "data/unipen.hpp"

namespace {

void check(bool ok) {
  if (!ok) std::abort();
}

void check_layout(const assocvae::data::UnipenSegments& s) {
  const std::size_t n = s.size();
  check(s.seg_stroke.size() == n + 1 && s.writer.size() == n && s.kind.size() == n &&
        s.file.size() == n && s.line.size() == n && s.rate.size() == n);
  check(s.seg_stroke.front() == 0 && s.stroke_point.front() == 0);
  for (std::size_t i = 0; i < n; ++i)
    check(s.seg_stroke[i] < s.seg_stroke[i + 1]);  // >= 1 stroke each
  check(static_cast<std::size_t>(s.seg_stroke.back()) + 1 == s.stroke_point.size());
  for (std::size_t k = 0; k + 1 < s.stroke_point.size(); ++k)
    check(s.stroke_point[k] < s.stroke_point[k + 1]);
  check(static_cast<std::size_t>(s.stroke_point.back()) * 2 == s.xy.size());
  for (double v : s.xy) check(std::isfinite(v));
  for (double r : s.rate) check(r >= 0 && std::isfinite(r));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    check_layout(
        assocvae::data::parse_unipen_text(text, "fuzz", "/nonexistent-assocvae-fuzz-root"));
  } catch (const assocvae::InvalidArgument&) {
    // refused with a message: the expected outcome for malformed input
  }
  return 0;
}
