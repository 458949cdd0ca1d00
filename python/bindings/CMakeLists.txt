# The private compiled module assocvae._core: a thin layer over assocvae_core.
# Each capability binds itself in bind_<capability>.cpp (see registry.hpp).
find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)

file(GLOB ASSOCVAE_BIND_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
python_add_library(_core MODULE ${ASSOCVAE_BIND_SOURCES} WITH_SOABI)
target_link_libraries(_core PRIVATE assocvae_core pybind11::headers)
# the version is pyproject.toml's (scikit-build-core passes it); an in-place build says "dev"
if(SKBUILD_PROJECT_VERSION)
  target_compile_definitions(_core PRIVATE ASSOCVAE_VERSION="${SKBUILD_PROJECT_VERSION}")
endif()
install(TARGETS _core DESTINATION assocvae)

if(ASSOCVAE_INPLACE)
  add_custom_command(
    TARGET _core
    POST_BUILD
    COMMAND ${CMAKE_COMMAND} -E copy $<TARGET_FILE:_core> ${PROJECT_SOURCE_DIR}/python/assocvae/
    COMMENT "Copying _core into python/assocvae for in-place use")
endif()
