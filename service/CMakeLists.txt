# imucal::service: the calibration service as a library, without DDS: the service (accept and
# version rules, correction of every sample), the state-file codec, the run loop over a
# SampleSource and the table of sources (`--source` specifications).
find_package(nlohmann_json 3.10 REQUIRED)

add_library(imucal_service
  src/service.cpp
  src/state_file.cpp
  src/state_compact.cpp
  src/json_guard.cpp
  src/text.cpp
  src/run_loop.cpp
  src/sources.cpp
  src/imu_mag_pairer.cpp
  src/shard.cpp
)
add_library(imucal::service ALIAS imucal_service)
target_include_directories(imucal_service PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
# nlohmann_json is header-only and used only inside the state codec (json_guard.hpp takes the
# caller's JSON type as a template argument): not part of the interface.
target_link_libraries(imucal_service
  PUBLIC imucal::estimator imucal::hardware imucal::simulation
  PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
imucal_configure_target(imucal_service)

imucal_install_library(imucal_service service)
