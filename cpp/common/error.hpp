// Error reporting shared by the whole engine.
//
// One exception family carries the file and line where it was raised. The
// bindings translate InvalidArgument to Python's ValueError, and Error (any
// other engine failure) to RuntimeError.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace assocvae {

/// Base of every exception the engine throws; what() includes file:line.
class Error : public std::runtime_error {
 public:
  Error(const std::string& msg, const char* file, int line)
      : std::runtime_error(msg + " [" + basename(file) + ":" + std::to_string(line) + "]"),
        message_(msg) {}
  /// The message without the source location.
  const std::string& message() const noexcept { return message_; }

 private:
  static std::string basename(const char* path) {
    std::string p(path);
    auto pos = p.find_last_of('/');
    return pos == std::string::npos ? p : p.substr(pos + 1);
  }
  std::string message_;
};

/// A caller passed something the function cannot accept (shape, range, NaN ...).
class InvalidArgument : public Error {
 public:
  using Error::Error;
};

/// A file or text could not be parsed.
class ParseError : public InvalidArgument {
 public:
  using InvalidArgument::InvalidArgument;
};

namespace detail {
template <typename... Args>
std::string concat(Args&&... args) {
  std::ostringstream os;
  (os << ... << args);
  return os.str();
}
}  // namespace detail

}  // namespace assocvae

/// Throw assocvae::InvalidArgument with a streamed message unless cond holds.
#define ASSOCVAE_CHECK(cond, ...)                                                          \
  do {                                                                                     \
    if (!(cond))                                                                           \
      throw ::assocvae::InvalidArgument(::assocvae::detail::concat(__VA_ARGS__), __FILE__, \
                                        __LINE__);                                         \
  } while (0)

/// Throw an exception of type T (an assocvae::Error) with a streamed message.
#define ASSOCVAE_THROW(T, ...) throw T(::assocvae::detail::concat(__VA_ARGS__), __FILE__, __LINE__)
