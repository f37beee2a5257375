# Pure math on Eigen: no I/O, no middleware.
add_library(imucal_estimator
  src/ellipse2d.cpp
  src/ellipsoid.cpp
  src/ellipsoid_mle.cpp
  src/gyro_filter.cpp
  src/gyro_temperature.cpp
  src/gyro_characterisation.cpp
  src/static_segments.cpp
  src/lab_pass.cpp
  src/online_ellipsoid.cpp
  src/online_pipeline.cpp
  src/calibration.cpp
  src/coverage.cpp
  src/naive.cpp
  src/statistics.cpp
  src/stillness.cpp
  src/wmm.cpp
)
add_library(imucal::estimator ALIAS imucal_estimator)
target_include_directories(imucal_estimator PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(imucal_estimator PUBLIC Eigen3::Eigen)
imucal_configure_target(imucal_estimator)
imucal_add_version_header(imucal_estimator)
# The lab fit's per-sample pass vectorises only when the square root need not set errno and the
# reduction may be reordered (OpenMP simd pragmas, no OpenMP runtime).
set_source_files_properties(src/lab_pass.cpp PROPERTIES COMPILE_OPTIONS
  "$<$<CXX_COMPILER_ID:GNU,Clang>:-fopenmp-simd;-fno-math-errno>")

imucal_install_library(imucal_estimator estimator)
