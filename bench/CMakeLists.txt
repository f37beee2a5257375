find_package(benchmark REQUIRED)

# imucal_add_bench(<name> SOURCES <files...> LIBS <targets...>): a Google Benchmark program.
function(imucal_add_bench name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} benchmark::benchmark benchmark::benchmark_main)
  imucal_configure_target(${name})
endfunction()

imucal_add_bench(bench_csv SOURCES bench_csv.cpp LIBS imucal::hardware)

imucal_add_bench(bench_ellipsoid SOURCES bench_ellipsoid.cpp LIBS imucal::estimator imucal::simulation)

# The Monte-Carlo efficiency study: a plain program (exit code 1 when mle misses its targets).
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
add_executable(study_ellipsoid_efficiency study_ellipsoid_efficiency.cpp)
target_include_directories(study_ellipsoid_efficiency PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_link_libraries(study_ellipsoid_efficiency PRIVATE imucal::estimator imucal::simulation
                      CLI11::CLI11 nlohmann_json::nlohmann_json)
imucal_configure_target(study_ellipsoid_efficiency)

imucal_add_bench(bench_gyro SOURCES bench_gyro.cpp LIBS imucal::estimator imucal::simulation)
# 24 h stability of the online pipeline (issue 3, Stability); --hours 0.2 runs as a ctest test.
add_executable(study_stability study_stability.cpp)
target_link_libraries(study_stability PRIVATE imucal::estimator imucal::simulation CLI11::CLI11)
imucal_configure_target(study_stability)
add_test(NAME study_stability_short COMMAND study_stability --hours 0.2 --checkpoint-s 60)

# Online ellipsoid estimator (issue 3): ns per update() and per solve(), and its Monte-Carlo study
# (exit code 1 when the online estimate misses its ratio targets, 4 when only NEES misses).
imucal_add_bench(bench_online SOURCES bench_online.cpp LIBS imucal::estimator imucal::simulation)
add_executable(study_online_efficiency study_online_efficiency.cpp)
target_include_directories(study_online_efficiency PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_link_libraries(study_online_efficiency PRIVATE imucal::estimator imucal::simulation
                      CLI11::CLI11 nlohmann_json::nlohmann_json)
imucal_configure_target(study_online_efficiency)

# Gyro characterisation (issue 6): the overlapping Allan deviation of a 1-hour log.
imucal_add_bench(bench_allan SOURCES bench_allan.cpp LIBS imucal::estimator imucal::simulation)
imucal_add_bench(bench_serial SOURCES bench_serial.cpp LIBS imucal::hardware)

# DDS (issue 4): raw -> OnlinePipeline relay (or `--service CMD`) -> corrected across processes on
# loopback, latency and throughput, next to ddsperf with the same config (docs/dds.md).
if(IMUCAL_WITH_DDS)
add_executable(bench_dds bench_dds.cpp)
target_link_libraries(bench_dds PRIVATE imucal::transport imucal::estimator imucal::simulation)
imucal_configure_target(bench_dds)
imucal_use_tcmalloc(bench_dds)  # like imucal: the benchmark's own writes and takes need the CPU too
# A hostile peer writing samples under new keys (scripts/flood_study.sh; docs/dds.md, a reader's bound on keys).
find_package(CycloneDDS REQUIRED)
add_executable(study_flood study_flood.cpp)
target_link_libraries(study_flood PRIVATE imucal::transport imucal_idl CycloneDDS::ddsc CLI11::CLI11)  # the plain reader: the C API
imucal_configure_target(study_flood)
endif()

# The service of `imucal run` in process, without DDS: CPU per raw sample for 1..1000 sensors.
imucal_add_bench(bench_service SOURCES bench_service.cpp
                 LIBS imucal::service imucal::simulation imucal::hardware)
imucal_use_tcmalloc(bench_service)  # the allocator imucal runs with
# Saving the service's state (issue 21): JSON against the compact state, full and incremental.
imucal_add_bench(bench_state SOURCES bench_state.cpp LIBS imucal::service imucal::simulation)
imucal_use_tcmalloc(bench_state)

# Gyro bias while moving (issue 18, item 4): the online pipeline on 60 s smooth tumbles against
# the bound of an ideal filter with the true calibrations (docs/online_gyro.md).
add_executable(study_online_gyro study_online_gyro.cpp)
target_link_libraries(study_online_gyro PRIVATE imucal::estimator imucal::simulation CLI11::CLI11)
imucal_configure_target(study_online_gyro)
# The online ellipsoids on the real recordings (issue 18): held-out norm std against the batch MLE
# per file and half, and restarts on a whole log (scripts/real-data-online, docs/real-data.md).
add_executable(study_real_data study_real_data.cpp)
target_link_libraries(study_real_data PRIVATE imucal::estimator imucal::hardware CLI11::CLI11)
target_include_directories(study_real_data PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
imucal_configure_target(study_real_data)
