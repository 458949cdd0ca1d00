# libFuzzer targets: every fuzz_<name>.cpp here defines LLVMFuzzerTestOneInput
# and becomes the executable fuzz_<name>; its seed corpus is
# tests/fuzz/corpus/<name>/ (run through scripts/fuzz.sh).
file(GLOB ASSOCVAE_FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cpp)
foreach(src ${ASSOCVAE_FUZZ_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE assocvae_core)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endforeach()
