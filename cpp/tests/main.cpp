#include <cstring>
#include <exception>
#include <iostream>

#include "harness.hpp"

int main(int argc, char** argv) {
  using namespace assocvae::test;
  const char* filter = argc > 1 ? argv[1] : nullptr;
  int passed = 0, failed = 0;
  for (const auto& c : registry()) {
    if (filter && c.name.find(filter) == std::string::npos) continue;
    failures_in_case() = 0;
    try {
      c.fn();
    } catch (const std::exception& e) {
      report(__FILE__, __LINE__, std::string("uncaught exception: ") + e.what());
    } catch (...) {
      report(__FILE__, __LINE__, "uncaught non-standard exception");
    }
    if (failures_in_case() == 0) {
      ++passed;
    } else {
      ++failed;
      std::cerr << "FAILED " << c.name << "\n";
    }
  }
  std::cout << passed << " passed, " << failed << " failed" << std::endl;
  return failed == 0 ? 0 : 1;
}
