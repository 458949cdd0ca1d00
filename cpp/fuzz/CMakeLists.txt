# libFuzzer targets: every fuzz_<name>.cpp here defines LLVMFuzzerTestOneInput
# and becomes the executable fuzz_<name>; its seed corpus is
# tests/fuzz/corpus/<name>/ (run through scripts/fuzz.sh).
#
# The targets link a small instrumented library holding only the parser
# sources (and what they use), so that building them does not need the whole
# engine: `cmake --build <dir> --target assocvae_fuzz_targets`.
add_library(assocvae_fuzz_core STATIC ${PROJECT_SOURCE_DIR}/cpp/data/unipen.cpp
                                      ${PROJECT_SOURCE_DIR}/cpp/common/parallel.cpp)
target_include_directories(assocvae_fuzz_core PUBLIC ${PROJECT_SOURCE_DIR}/cpp)
target_link_libraries(assocvae_fuzz_core PUBLIC Threads::Threads)

file(GLOB ASSOCVAE_FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cpp)
add_custom_target(assocvae_fuzz_targets)
foreach(src ${ASSOCVAE_FUZZ_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE assocvae_fuzz_core)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(assocvae_fuzz_targets ${name})
endforeach()
