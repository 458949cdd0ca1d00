#include "data/unipen.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <set>
#include <sstream>
#include <string_view>
#include <unordered_map>
#include <unordered_set>

#include "common/error.hpp"
#include "common/parallel.hpp"

namespace assocvae::data {

namespace {

// Keywords of the UniPen 1.0 definition (unipen.def); files may declare more
// with .KEYWORD.
const char* const kKeywords[] = {"KEYWORD",
                                 "RESERVE",
                                 "COMMENT",
                                 "INCLUDE",
                                 "VERSION",
                                 "DATA_SOURCE",
                                 "DATA_ID",
                                 "COORD",
                                 "HIERARCHY",
                                 "DATA_CONTACT",
                                 "DATA_INFO",
                                 "SETUP",
                                 "PAD",
                                 "ALPHABET",
                                 "ALPHABET_FREQ",
                                 "LEXICON_SOURCE",
                                 "LEXICON_ID",
                                 "LEXICON_CONTACT",
                                 "LEXICON_INFO",
                                 "LEXICON",
                                 "LEXICON_FREQ",
                                 "X_DIM",
                                 "Y_DIM",
                                 "H_LINE",
                                 "V_LINE",
                                 "X_POINTS_PER_INCH",
                                 "Y_POINTS_PER_INCH",
                                 "Z_POINTS_PER_INCH",
                                 "X_POINTS_PER_MM",
                                 "Y_POINTS_PER_MM",
                                 "Z_POINTS_PER_MM",
                                 "POINTS_PER_GRAM",
                                 "POINTS_PER_SECOND",
                                 "PEN_DOWN",
                                 "PEN_UP",
                                 "DT",
                                 "DATE",
                                 "STYLE",
                                 "WRITER_ID",
                                 "COUNTRY",
                                 "HAND",
                                 "AGE",
                                 "SEX",
                                 "SKILL",
                                 "WRITER_INFO",
                                 "SEGMENT",
                                 "START_SET",
                                 "START_BOX",
                                 "REC_SOURCE",
                                 "REC_ID",
                                 "REC_CONTACT",
                                 "REC_INFO",
                                 "IMPLEMENT",
                                 "TRAINING_SET",
                                 "TEST_SET",
                                 "ADAPT_SET",
                                 "LEXICON_SET",
                                 "REC_TIME",
                                 "REC_LABELS",
                                 "REC_SCORES"};

const std::unordered_set<std::string_view>& builtin_keywords() {
  static const std::unordered_set<std::string_view> set(std::begin(kKeywords), std::end(kKeywords));
  return set;
}

[[noreturn]] void fail(const std::string& file, std::size_t line, const std::string& what) {
  ASSOCVAE_THROW(ParseError, file, ":", line, ": ", what);
}

inline bool is_space(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v';
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
  while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
  return s;
}

// Next whitespace-separated token of s (advancing s); empty at the end.
std::string_view next_token(std::string_view& s) {
  std::size_t i = 0;
  while (i < s.size() && is_space(s[i])) ++i;
  std::size_t j = i;
  while (j < s.size() && !is_space(s[j])) ++j;
  std::string_view tok = s.substr(i, j - i);
  s.remove_prefix(j);
  return tok;
}

bool parse_double(std::string_view tok, double& out) {
  const char* b = tok.data();
  const char* e = b + tok.size();
  if (b != e && *b == '+') ++b;
  auto r = std::from_chars(b, e, out);
  return r.ec == std::errc() && r.ptr == e && b != e;
}

bool parse_index(std::string_view tok, long long& out) {
  if (tok.empty()) return false;
  auto r = std::from_chars(tok.data(), tok.data() + tok.size(), out);
  return r.ec == std::errc() && r.ptr == tok.data() + tok.size() && out >= 0;
}

struct Component {
  std::int64_t start;  // index of the first point in Parser::xy_ (in points)
  std::int64_t count;
  bool down;
};

struct PendingSegment {
  std::string kind, delineation, label, writer, file;
  std::size_t line;
  double rate;
};

// A parsed include file that only holds pen data and header keywords (no
// .SEGMENT, .START_SET, .INCLUDE or .KEYWORD): its effect on the parser state
// does not depend on what came before, except the .COORD layout (part of the key).
struct CachedInclude {
  std::vector<double> xy;
  std::vector<Component> comps;
  std::string writer;
  bool has_writer = false;
  double rate = 0.0;
  int ncol = 2, ix = 0, iy = 1;
};

// Include files referenced more than once by a batch of segment files are
// parsed once; an entry is dropped after its last expected use.
class IncludeCache {
 public:
  void expect(const std::string& name) { ++uses_[name]; }
  bool shared(const std::string& name) const {
    auto it = uses_.find(name);
    return it != uses_.end() && it->second > 1;
  }
  std::shared_ptr<const CachedInclude> take(const std::string& key) {
    std::lock_guard<std::mutex> lock(m_);
    auto it = entries_.find(key);
    if (it == entries_.end()) return nullptr;
    auto hit = it->second;
    if (--remaining_[key] <= 0) {
      entries_.erase(it);
      remaining_.erase(key);
    }
    return hit;
  }
  void reject(const std::string& key) {
    std::lock_guard<std::mutex> lock(m_);
    rejected_.insert(key);
  }
  bool rejected(const std::string& key) {
    std::lock_guard<std::mutex> lock(m_);
    return rejected_.count(key) > 0;
  }
  void put(const std::string& key, const std::string& name,
           std::shared_ptr<const CachedInclude> e) {
    std::lock_guard<std::mutex> lock(m_);
    if (entries_.count(key)) return;  // another thread parsed it meanwhile
    entries_[key] = std::move(e);
    remaining_[key] = uses_.at(name) - 1;
  }

 private:
  std::unordered_map<std::string, int> uses_;  // filled before the parallel phase, then read-only
  std::mutex m_;
  std::unordered_map<std::string, std::shared_ptr<const CachedInclude>> entries_;
  std::unordered_map<std::string, int> remaining_;
  std::set<std::string> rejected_;
};

class Parser {
 public:
  Parser(std::string include_root, UnipenSegments& out, IncludeCache* cache = nullptr)
      : include_root_(std::move(include_root)), out_(out), cache_(cache) {}

  void run(const std::string& text, const std::string& name, int depth) {
    std::size_t line_no = 0;
    std::size_t pos = 0;
    const std::size_t n = text.size();
    while (pos < n) {
      std::size_t eol = text.find('\n', pos);
      if (eol == std::string::npos) eol = n;
      std::string_view line(text.data() + pos, eol - pos);
      pos = eol + 1;
      ++line_no;
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      if (line.size() >= 2 && line[0] == '.' && line[1] >= 'A' && line[1] <= 'Z') {
        keyword(line, name, line_no, depth);
      } else if (in_pen_) {
        points(line, name, line_no);
      }
      // Continuation lines of other keywords (free text, lists) are ignored.
    }
    close_block();
  }

  void finish() {
    close_block();
    resolve();
  }

 private:
  void keyword(std::string_view line, const std::string& file, std::size_t line_no, int depth) {
    close_block();
    std::string_view rest = line.substr(1);
    std::string_view kw = next_token(rest);
    if (!builtin_keywords().count(kw) && !declared_.count(std::string(kw)))
      fail(file, line_no, "unknown keyword ." + std::string(kw));
    if (kw == "PEN_DOWN" || kw == "PEN_UP") {
      in_pen_ = true;
      pen_down_ = kw == "PEN_DOWN";
      block_start_ = static_cast<std::int64_t>(xy_.size() / 2);
      if (!trim(rest).empty()) points(rest, file, line_no);
    } else if (kw == "SEGMENT") {
      impure_ = true;
      segment(rest, file, line_no);
    } else if (kw == "INCLUDE") {
      std::string inc(trim(rest));
      if (inc.empty()) fail(file, line_no, ".INCLUDE without a file name");
      if (depth >= 16) fail(file, line_no, "includes nested deeper than 16 levels");
      if (inc.find('\0') != std::string::npos)
        fail(file, line_no, ".INCLUDE name contains a NUL byte");
      if (!include_root_.empty() &&
          (inc[0] == '/' || inc == ".." || inc.compare(0, 3, "../") == 0 ||
           inc.find("/../") != std::string::npos ||
           (inc.size() >= 3 && inc.compare(inc.size() - 3, 3, "/..") == 0)))
        fail(file, line_no, "include '" + inc + "' leaves the include root");
      std::string path = include_root_.empty() ? inc : include_root_ + "/" + inc;
      if (cache_ && depth == 0 && cache_->shared(inc)) {
        if (include_cached(inc, path, file, line_no, depth)) return;
      }
      std::string text;
      if (!read_file(path, text))
        fail(file, line_no, "missing include '" + inc + "' (no file " + path + ")");
      run(text, path, depth + 1);
    } else if (kw == "COORD") {
      coord(rest, file, line_no);
    } else if (kw == "WRITER_ID") {
      writer_ = std::string(trim(rest));
      has_writer_ = true;
    } else if (kw == "POINTS_PER_SECOND") {
      double r;
      std::string_view tok = next_token(rest);
      if (!parse_double(tok, r) || !(r > 0))
        fail(file, line_no, ".POINTS_PER_SECOND needs a positive number");
      rate_ = r;
    } else if (kw == "START_SET") {
      impure_ = true;
      resolve();
      components_.clear();
      xy_.clear();
    } else if (kw == "KEYWORD") {
      impure_ = true;
      std::string_view name = next_token(rest);
      if (name.size() < 2 || name[0] != '.') fail(file, line_no, ".KEYWORD needs a keyword name");
      declared_.insert(std::string(name.substr(1)));
    }
  }

  // Apply a shared include from the cache (parsing it in isolation on a
  // miss); false if the file turned out not to be cacheable.
  bool include_cached(const std::string& inc, const std::string& path, const std::string& file,
                      std::size_t line_no, int depth) {
    const std::string key =
        path + "|" + std::to_string(ncol_) + "," + std::to_string(ix_) + "," + std::to_string(iy_);
    if (cache_->rejected(key)) return false;
    std::shared_ptr<const CachedInclude> hit = cache_->take(key);
    if (!hit) {
      std::string text;
      if (!read_file(path, text))
        fail(file, line_no, "missing include '" + inc + "' (no file " + path + ")");
      UnipenSegments none;
      Parser sub(include_root_, none, nullptr);
      sub.ncol_ = ncol_;
      sub.ix_ = ix_;
      sub.iy_ = iy_;
      sub.declared_ = declared_;
      sub.run(text, path, depth + 1);
      if (sub.impure_) {  // segments or sets inside: parse it inline, now and later
        cache_->reject(key);
        return false;
      }
      auto e = std::make_shared<CachedInclude>();
      e->xy = std::move(sub.xy_);
      e->comps = std::move(sub.components_);
      e->writer = sub.writer_;
      e->has_writer = sub.has_writer_;
      e->rate = sub.rate_;
      e->ncol = sub.ncol_;
      e->ix = sub.ix_;
      e->iy = sub.iy_;
      hit = e;
      cache_->put(key, inc, e);
    }
    const auto base = static_cast<std::int64_t>(xy_.size() / 2);
    xy_.insert(xy_.end(), hit->xy.begin(), hit->xy.end());
    for (const Component& c : hit->comps) components_.push_back({c.start + base, c.count, c.down});
    if (hit->has_writer) writer_ = hit->writer;
    if (hit->rate > 0) rate_ = hit->rate;
    ncol_ = hit->ncol;
    ix_ = hit->ix;
    iy_ = hit->iy;
    return true;
  }

  void coord(std::string_view rest, const std::string& file, std::size_t line_no) {
    int ncol = 0, ix = -1, iy = -1;
    for (std::string_view t = next_token(rest); !t.empty(); t = next_token(rest), ++ncol) {
      if (t == "X") ix = ncol;
      if (t == "Y") iy = ncol;
    }
    if (ix < 0 || iy < 0) fail(file, line_no, ".COORD must declare at least X and Y");
    ncol_ = ncol;
    ix_ = ix;
    iy_ = iy;
  }

  void points(std::string_view line, const std::string& file, std::size_t line_no) {
    int col = 0;
    double x = 0, y = 0;
    for (std::string_view t = next_token(line); !t.empty(); t = next_token(line)) {
      double v;
      if (!parse_double(t, v) || !std::isfinite(v))
        fail(file, line_no,
             "expected a finite number in a pen block, got '" + std::string(t) + "'");
      if (col == ix_) x = v;
      if (col == iy_) y = v;
      if (++col == ncol_) {
        xy_.push_back(x);
        xy_.push_back(y);
        col = 0;
      }
    }
    if (col != 0)
      fail(file, line_no,
           "wrong point count: a line must hold whole points of " + std::to_string(ncol_) +
               " values (.COORD)");
  }

  void close_block() {
    if (!in_pen_) return;
    in_pen_ = false;
    std::int64_t end = static_cast<std::int64_t>(xy_.size() / 2);
    if (end > block_start_) components_.push_back({block_start_, end - block_start_, pen_down_});
  }

  void segment(std::string_view rest, const std::string& file, std::size_t line_no) {
    PendingSegment s;
    s.kind = std::string(next_token(rest));
    if (s.kind.empty()) fail(file, line_no, ".SEGMENT without a type");
    s.delineation = std::string(next_token(rest));
    if (s.delineation.empty()) fail(file, line_no, ".SEGMENT without a delineation");
    next_token(rest);  // quality (BAD / OK / GOOD / ?), may be omitted with the label
    std::string_view r = trim(rest);
    if (r.empty()) return;  // unlabelled segment: not kept
    if (r.front() != '"') fail(file, line_no, "segment label must be in double quotes");
    std::string label;
    std::size_t i = 1;
    bool closed = false;
    for (; i < r.size(); ++i) {
      char c = r[i];
      if (c == '\\' && i + 1 < r.size()) {
        char e = r[++i];
        label.push_back(e == 't' ? '\t' : e == 'n' ? '\n' : e);
      } else if (c == '"') {
        closed = true;
        break;
      } else {
        label.push_back(is_space(c) ? ' ' : c);
      }
    }
    if (!closed) fail(file, line_no, "unterminated segment label");
    s.label = std::move(label);
    s.writer = writer_;
    s.file = file;
    s.line = line_no;
    s.rate = rate_;
    pending_.push_back(std::move(s));
  }

  struct Item {
    long long a, m, b, n;  // m, n = -1: default
  };

  static bool parse_ref(std::string_view s, long long& c, long long& p) {
    auto colon = s.find(':');
    p = -1;
    if (colon == std::string_view::npos) return parse_index(s, c);
    return parse_index(s.substr(0, colon), c) && parse_index(s.substr(colon + 1), p);
  }

  void resolve() {
    for (const PendingSegment& s : pending_) resolve_one(s);
    pending_.clear();
  }

  void resolve_one(const PendingSegment& s) {
    const std::string& d = s.delineation;
    const auto ncomp = static_cast<long long>(components_.size());
    std::size_t strokes_before = out_.stroke_point.size();
    std::size_t pos = 0;
    bool any = false;
    while (pos <= d.size()) {
      std::size_t comma = d.find(',', pos);
      if (comma == std::string::npos) comma = d.size();
      std::string_view item(d.data() + pos, comma - pos);
      pos = comma + 1;
      Item it{};
      auto dash = item.find('-');
      bool ok;
      if (dash == std::string_view::npos) {
        ok = parse_ref(item, it.a, it.m);
        it.b = it.a;
        it.n = -1;
      } else {
        ok = parse_ref(item.substr(0, dash), it.a, it.m) &&
             parse_ref(item.substr(dash + 1), it.b, it.n);
      }
      if (!ok) fail(s.file, s.line, "bad segment delineation '" + d + "'");
      if (it.a >= ncomp || it.b >= ncomp)
        fail(s.file, s.line,
             "component range out of bounds in '" + d + "': the data has " + std::to_string(ncomp) +
                 " components");
      if (it.b < it.a) fail(s.file, s.line, "decreasing component range in '" + d + "'");
      for (long long c = it.a; c <= it.b; ++c) {
        const Component& comp = components_[static_cast<std::size_t>(c)];
        long long first = (c == it.a && it.m >= 0) ? it.m : 0;
        long long last = (c == it.b && it.n >= 0) ? it.n : comp.count - 1;
        if (first >= comp.count || last >= comp.count)
          fail(s.file, s.line,
               "point index out of bounds in '" + d + "': component " + std::to_string(c) +
                   " has " + std::to_string(comp.count) + " points");
        if (last < first) fail(s.file, s.line, "empty point range in '" + d + "'");
        if (!comp.down) continue;
        const double* src = xy_.data() + 2 * (comp.start + first);
        out_.xy.insert(out_.xy.end(), src, src + 2 * (last - first + 1));
        out_.stroke_point.push_back(static_cast<std::int64_t>(out_.xy.size() / 2));
        any = true;
      }
      if (comma == d.size()) break;
    }
    if (!any) {
      out_.stroke_point.resize(strokes_before);
      fail(s.file, s.line, "empty strokes: segment '" + d + "' has no pen-down points");
    }
    out_.seg_stroke.push_back(static_cast<std::int64_t>(out_.stroke_point.size() - 1));
    out_.label.push_back(s.label);
    out_.writer.push_back(s.writer.empty() ? writer_ : s.writer);
    out_.kind.push_back(s.kind);
    out_.file.push_back(0);
    out_.line.push_back(static_cast<std::int32_t>(s.line));
    out_.rate.push_back(s.rate > 0 ? s.rate : rate_);
  }

 public:
  static bool read_file(const std::string& path, std::string& text) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec))
      return false;  // a folder "opens" but has no size
    std::ifstream f(path, std::ios::binary);
    if (!f) return false;
    f.seekg(0, std::ios::end);
    std::streamoff size = f.tellg();
    if (size < 0) return false;
    f.seekg(0, std::ios::beg);
    text.resize(static_cast<std::size_t>(size));
    f.read(text.data(), size);
    return static_cast<bool>(f) || f.eof();
  }

 private:
  std::string include_root_;
  UnipenSegments& out_;
  IncludeCache* cache_ = nullptr;
  bool impure_ = false, has_writer_ = false;
  std::vector<double> xy_;
  std::vector<Component> components_;
  std::vector<PendingSegment> pending_;
  std::set<std::string> declared_;
  std::string writer_;
  double rate_ = 0.0;
  int ncol_ = 2, ix_ = 0, iy_ = 1;
  bool in_pen_ = false, pen_down_ = false;
  std::int64_t block_start_ = 0;
};

}  // namespace

void UnipenSegments::append(const UnipenSegments& o, std::int32_t file_offset) {
  const auto point_base = static_cast<std::int64_t>(xy.size() / 2);
  const auto stroke_base = static_cast<std::int64_t>(stroke_point.size() - 1);
  xy.insert(xy.end(), o.xy.begin(), o.xy.end());
  for (std::size_t k = 1; k < o.stroke_point.size(); ++k)
    stroke_point.push_back(o.stroke_point[k] + point_base);
  for (std::size_t k = 1; k < o.seg_stroke.size(); ++k)
    seg_stroke.push_back(o.seg_stroke[k] + stroke_base);
  label.insert(label.end(), o.label.begin(), o.label.end());
  writer.insert(writer.end(), o.writer.begin(), o.writer.end());
  kind.insert(kind.end(), o.kind.begin(), o.kind.end());
  for (auto f : o.file) file.push_back(f + file_offset);
  line.insert(line.end(), o.line.begin(), o.line.end());
  rate.insert(rate.end(), o.rate.begin(), o.rate.end());
}

UnipenSegments parse_unipen_text(const std::string& text, const std::string& name,
                                 const std::string& include_root) {
  UnipenSegments out;
  Parser p(include_root, out);
  p.run(text, name, 0);
  p.finish();
  return out;
}

UnipenSegments parse_unipen_file(const std::string& path, const std::string& include_root) {
  std::string text;
  if (!Parser::read_file(path, text)) ASSOCVAE_THROW(ParseError, path, ": cannot read the file");
  return parse_unipen_text(text, path, include_root);
}

UnipenSegments parse_unipen_files(const std::vector<std::string>& paths,
                                  const std::string& include_root, int threads) {
  const auto n = static_cast<std::ptrdiff_t>(paths.size());
  // Read the segment files and count how often each include is referenced.
  std::vector<std::string> texts(paths.size());
  std::vector<char> readable(paths.size(), 0);
  IncludeCache cache;
  for (std::size_t i = 0; i < paths.size(); ++i) {
    readable[i] = Parser::read_file(paths[i], texts[i]);
    if (!readable[i]) continue;
    std::size_t pos = 0;
    const std::string& t = texts[i];
    while ((pos = t.find(".INCLUDE", pos)) != std::string::npos) {
      if (pos == 0 || t[pos - 1] == '\n') {
        std::size_t eol = t.find('\n', pos);
        std::string_view rest(t.data() + pos + 8,
                              (eol == std::string::npos ? t.size() : eol) - pos - 8);
        cache.expect(std::string(trim(rest)));
      }
      pos += 8;
    }
  }
  std::vector<UnipenSegments> parts(paths.size());
  std::vector<std::exception_ptr> errors(paths.size());
  ThreadPool::shared(threads).for_each_dynamic(n, [&](std::ptrdiff_t i) {
    const auto k = static_cast<std::size_t>(i);
    try {
      if (!readable[k]) ASSOCVAE_THROW(ParseError, paths[k], ": cannot read the file");
      Parser p(include_root, parts[k], &cache);
      p.run(texts[k], paths[k], 0);
      p.finish();
      std::string().swap(texts[k]);
    } catch (...) {
      errors[k] = std::current_exception();
    }
  });
  for (auto& e : errors)
    if (e) std::rethrow_exception(e);
  UnipenSegments out;
  std::size_t npts = 0, nstr = 0, nseg = 0;
  for (auto& p : parts) {
    npts += p.xy.size();
    nstr += p.stroke_point.size();
    nseg += p.label.size();
  }
  out.xy.reserve(npts);
  out.stroke_point.reserve(nstr + 1);
  out.seg_stroke.reserve(nseg + 1);
  for (std::size_t i = 0; i < parts.size(); ++i) {
    out.append(parts[i], static_cast<std::int32_t>(i));
    UnipenSegments().xy.swap(parts[i].xy);
  }
  return out;
}

}  // namespace assocvae::data
