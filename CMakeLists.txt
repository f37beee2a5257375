cmake_minimum_required(VERSION 3.25)
project(imucal VERSION 0.2.0 LANGUAGES C CXX)  # C: idlc generates the DDS types in C

# A default build type only when none is given (multi-config generators choose their own).
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(IMUCAL_BUILD_TESTS "Build the GoogleTest suite" ON)
option(IMUCAL_BUILD_BENCH "Build the Google Benchmark programs and studies" ON)
# OFF: the libraries without DDS (estimator, hardware, simulation, service) on Eigen and the
# header-only nlohmann_json alone; no Cyclone DDS, CLI11 or gnuplot. transport, the imucal
# command line (it publishes over DDS) and the DDS tests and benchmarks are left out.
option(IMUCAL_WITH_DDS "Build the DDS transport and the imucal command line" ON)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

include(cmake/imucal_target.cmake)
include(cmake/imucal_version.cmake)
include(cmake/imucal_install.cmake)
include(cmake/imucal_man.cmake)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)

# tcmalloc (gperftools) for the executables that move DDS samples at 100 kHz: with glibc's
# allocator, malloc, free and realloc took about a fifth of `imucal run --source dds` in perf
# (Cyclone's serialiser grows its buffer by realloc; the receive thread and the service thread
# contend for the arena lock; heap growth page-faults). docs/dds.md has the measurements.
option(IMUCAL_TCMALLOC "Link imucal and its DDS benchmarks with tcmalloc_minimal" ON)
if(IMUCAL_TCMALLOC)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(TCMALLOC IMPORTED_TARGET libtcmalloc_minimal)
  if(NOT TCMALLOC_FOUND)
    message(WARNING "libtcmalloc_minimal not found (Debian: libgoogle-perftools-dev): "
                    "imucal uses glibc's malloc, about 25 % more CPU per DDS sample")
  endif()
endif()

add_subdirectory(estimator)
add_subdirectory(simulation)
add_subdirectory(hardware)
add_subdirectory(service)
if(IMUCAL_WITH_DDS)
  add_subdirectory(transport)
  add_subdirectory(app)
endif()
imucal_install_package()
include(cmake/imucal_package.cmake)

if(IMUCAL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(IMUCAL_BUILD_BENCH)
  add_subdirectory(bench)
endif()
