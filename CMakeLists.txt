cmake_minimum_required(VERSION 3.18)
project(assocvae LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE
      Release
      CACHE STRING "Build type" FORCE)
endif()

option(ASSOCVAE_PYTHON "Build the Python extension module assocvae._core" ON)
option(ASSOCVAE_TESTS "Build the C++ unit tests (CTest)" OFF)
option(ASSOCVAE_NATIVE "Compile for this machine's CPU (-march=native)" OFF)
option(ASSOCVAE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(ASSOCVAE_FUZZ "Build the libFuzzer targets in cpp/fuzz (needs clang)" OFF)
option(ASSOCVAE_INPLACE "Also copy the built module into python/assocvae (development)" OFF)

if(NOT SKBUILD
   AND ASSOCVAE_PYTHON
   AND NOT ASSOCVAE_INPLACE)
  message(WARNING "Building by hand. To install the package use:\n"
                  "  pip install --no-build-isolation -ve .\n"
                  "or configure with -DASSOCVAE_INPLACE=ON for an in-place development build.")
endif()

# Compilation cache: a fresh clone on a machine that built the engine before
# recompiles nothing (the scripts set CCACHE_BASEDIR to the checkout, so hits do
# not depend on where the clone lives).
option(ASSOCVAE_CCACHE "Use ccache when it is installed" ON)
if(ASSOCVAE_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  find_program(ASSOCVAE_CCACHE_PROGRAM ccache)
  if(ASSOCVAE_CCACHE_PROGRAM)
    set(CMAKE_CXX_COMPILER_LAUNCHER "${ASSOCVAE_CCACHE_PROGRAM}")
  endif()
endif()

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)

add_compile_options(-Wall -Wextra)
if(ASSOCVAE_NATIVE)
  add_compile_options(-march=native)
endif()
if(ASSOCVAE_FUZZ)
  # coverage instrumentation for the whole engine; the targets add the fuzzer main
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
elseif(ASSOCVAE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

add_subdirectory(cpp)

if(ASSOCVAE_PYTHON)
  add_subdirectory(python/bindings)
endif()

if(ASSOCVAE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "ASSOCVAE_FUZZ needs clang (configure with -DCMAKE_CXX_COMPILER=clang++)")
  endif()
  add_subdirectory(cpp/fuzz)
endif()

if(ASSOCVAE_TESTS)
  enable_testing()
  add_subdirectory(cpp/tests)
endif()
