// A minimal unit-test harness for the C++ engine (no external dependency).
//
//   ASSOCVAE_TEST(name) { CHECK(cond); CHECK_NEAR(a, b, tol); CHECK_THROWS(expr, Type); }
//
// The runner executes every registered case (or those whose name contains the
// first command-line argument), prints one line per failure and a closing
// "N passed, N failed" line, and exits non-zero on any failure.
#pragma once

#include <cmath>
#include <functional>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

namespace assocvae::test {

struct Case {
  std::string name;
  std::function<void()> fn;
};

inline std::vector<Case>& registry() {
  static std::vector<Case> cases;
  return cases;
}

struct Failure {
  std::string what;
};

inline int& failures_in_case() {
  static int n = 0;
  return n;
}

inline void report(const char* file, int line, const std::string& msg) {
  std::cerr << "  FAIL " << file << ":" << line << ": " << msg << "\n";
  ++failures_in_case();
}

struct Registrar {
  Registrar(const char* name, std::function<void()> fn) {
    registry().push_back({name, std::move(fn)});
  }
};

}  // namespace assocvae::test

#define ASSOCVAE_TEST_CAT2(a, b) a##b
#define ASSOCVAE_TEST_CAT(a, b) ASSOCVAE_TEST_CAT2(a, b)
#define ASSOCVAE_TEST(name)                                              \
  static void ASSOCVAE_TEST_CAT(test_fn_, name)();                       \
  static ::assocvae::test::Registrar ASSOCVAE_TEST_CAT(test_reg_, name)( \
      #name, &ASSOCVAE_TEST_CAT(test_fn_, name));                        \
  static void ASSOCVAE_TEST_CAT(test_fn_, name)()

#define CHECK(cond)                                                                \
  do {                                                                             \
    if (!(cond)) ::assocvae::test::report(__FILE__, __LINE__, "CHECK(" #cond ")"); \
  } while (0)

#define CHECK_NEAR(a, b, tol)                                                  \
  do {                                                                         \
    double va_ = static_cast<double>(a), vb_ = static_cast<double>(b);         \
    if (!(std::abs(va_ - vb_) <= (tol))) {                                     \
      std::ostringstream os_;                                                  \
      os_ << "CHECK_NEAR(" #a ", " #b ", " #tol "): " << va_ << " vs " << vb_; \
      ::assocvae::test::report(__FILE__, __LINE__, os_.str());                 \
    }                                                                          \
  } while (0)

#define CHECK_THROWS(expr, Type)                                                                  \
  do {                                                                                            \
    bool thrown_ = false;                                                                         \
    try {                                                                                         \
      (void)(expr);                                                                               \
    } catch (const Type&) {                                                                       \
      thrown_ = true;                                                                             \
    } catch (...) {                                                                               \
    }                                                                                             \
    if (!thrown_) ::assocvae::test::report(__FILE__, __LINE__, "expected " #Type " from " #expr); \
  } while (0)
