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
