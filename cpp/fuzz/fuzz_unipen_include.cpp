// libFuzzer target: UniPen segment files that include a pen-data file.
//
// The input is split at its first NUL byte: the part before it is written to
// <tmp>/inc.dat (the pen data), the part after is the segment file, which is
// given a leading ".INCLUDE inc.dat" line. This drives the include, component
// counting and delineation code on data written by the fuzzer, both through
// parse_unipen_text and through the multi-file reader parse_unipen_files
// (with its include cache), whose results must agree.
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "common/error.hpp"
#include "data/unipen.hpp"

namespace {

void check(bool ok) {
  if (!ok) std::abort();
}

std::string make_root() {
  char tmpl[] = "/tmp/assocvae-fuzz-XXXXXX";
  const char* dir = mkdtemp(tmpl);
  check(dir != nullptr);
  return dir;
}

void write(const std::string& path, const std::string& text) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  check(f != nullptr);
  check(std::fwrite(text.data(), 1, text.size(), f) == text.size());
  std::fclose(f);
}

bool same(const assocvae::data::UnipenSegments& a, const assocvae::data::UnipenSegments& b) {
  return a.xy == b.xy && a.stroke_point == b.stroke_point && a.seg_stroke == b.seg_stroke &&
         a.label == b.label && a.writer == b.writer && a.kind == b.kind && a.line == b.line &&
         a.rate == b.rate;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string root = make_root();
  const std::string all(reinterpret_cast<const char*>(data), size);
  const std::size_t cut = all.find('\0');
  const std::string inc = all.substr(0, cut);
  const std::string seg =
      ".INCLUDE inc.dat\n" + (cut == std::string::npos ? std::string() : all.substr(cut + 1));
  write(root + "/inc.dat", inc);
  write(root + "/seg.dat", seg);
  bool ok_text = false, ok_files = false;
  assocvae::data::UnipenSegments a, b;
  try {
    a = assocvae::data::parse_unipen_text(seg, root + "/seg.dat", root);
    ok_text = true;
  } catch (const assocvae::InvalidArgument&) {
  }
  try {
    b = assocvae::data::parse_unipen_files({root + "/seg.dat", root + "/seg.dat"}, root, 1);
    ok_files = true;
  } catch (const assocvae::InvalidArgument&) {
  }
  check(ok_text == ok_files);
  if (ok_text) {
    check(b.size() == 2 * a.size());
    for (double v : a.xy) check(std::isfinite(v));
    assocvae::data::UnipenSegments twice = a;
    twice.append(a, 1);
    check(same(twice, b));
  }
  return 0;
}
