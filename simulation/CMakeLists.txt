# Synthetic sources with known truth; depends on the estimator's types only.
add_library(imucal_simulation
  src/tumble.cpp
  src/scenario.cpp
  src/gyro_cases.cpp
)
add_library(imucal::simulation ALIAS imucal_simulation)
target_include_directories(imucal_simulation PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(imucal_simulation PUBLIC imucal::estimator)
imucal_configure_target(imucal_simulation)

imucal_install_library(imucal_simulation simulation)
