# hvr — headless hybrid volume renderer. One static library per module; the links are the
# dependency graph of shared/DESIGN.md (app -> raycast -> core).
cmake_minimum_required(VERSION 3.25)
project(hvr VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(HVR_WERROR "Treat warnings as errors (on in CI)" OFF)
option(HVR_FUZZ "Build the libFuzzer targets in tests/fuzz (clang)" OFF)
add_compile_options(-Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)
if(HVR_WERROR)
  add_compile_options(-Werror)
endif()
if(HVR_FUZZ)
  # Coverage feedback from the libraries too, not only from each fuzz target's own file: without
  # it libFuzzer sees about 150 edges of a parser thousands of edges long.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

find_package(glm REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
# OpenImageIO through pkg-config: Debian's CMake config for it demands the openimageio-tools
# binaries (and Qt with them), which the build does not need.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
# niftiio by hand: Debian's NIFTI CMake config points at /usr/lib/libznz.so.3.0.0, which the
# package installs under the multiarch folder instead.
find_library(NIFTIIO_LIBRARY niftiio REQUIRED)
find_library(ZNZ_LIBRARY znz REQUIRED)
find_path(NIFTI_INCLUDE_DIR nifti1_io.h PATH_SUFFIXES nifti REQUIRED)
add_library(hvr_niftiio INTERFACE)
target_include_directories(hvr_niftiio SYSTEM INTERFACE ${NIFTI_INCLUDE_DIR})
target_link_libraries(hvr_niftiio INTERFACE ${NIFTIIO_LIBRARY} ${ZNZ_LIBRARY} m)
find_package(ZLIB REQUIRED)
find_package(OpenMP REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)

add_subdirectory(core)
add_subdirectory(raycast)
add_subdirectory(voxellist)
add_subdirectory(gl)
add_subdirectory(sweep)
add_subdirectory(app)

enable_testing()
add_subdirectory(tests)
add_subdirectory(bench)
