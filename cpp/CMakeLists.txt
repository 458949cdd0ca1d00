# The engine: one static library, no Python in it. Every capability has a
# folder of its own (common, data, robot, ilqr, motion, vae, gmm, cem); all
# .cpp files below those folders are part of the library.
file(GLOB_RECURSE ASSOCVAE_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/*.cpp)
list(FILTER ASSOCVAE_CORE_SOURCES EXCLUDE REGEX ".*/cpp/(tests|fuzz)/.*")
add_library(assocvae_core STATIC ${ASSOCVAE_CORE_SOURCES})
target_include_directories(assocvae_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(assocvae_core PUBLIC Eigen3::Eigen Threads::Threads)
target_compile_definitions(assocvae_core PUBLIC EIGEN_MPL2_ONLY)
