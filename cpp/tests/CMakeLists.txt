# C++ unit tests: one executable linking the same engine library; every
# test_*.cpp here registers its cases with the small harness in harness.hpp.
file(GLOB ASSOCVAE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(assocvae_cpp_tests ${ASSOCVAE_TEST_SOURCES})
target_link_libraries(assocvae_cpp_tests PRIVATE assocvae_core)
target_compile_definitions(assocvae_cpp_tests PRIVATE ASSOCVAE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_test(NAME assocvae_cpp_tests COMMAND assocvae_cpp_tests)
