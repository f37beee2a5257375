# Sources of real samples: sample files (read and written), serial lines, the MPU-9250 over I2C,
# and the replay of a recorded file.
add_library(imucal_hardware
  src/units.cpp
  src/line_parser.cpp
  src/sample_file.cpp
  src/waker.cpp
  src/line_framer.cpp
  src/replay_source.cpp
  src/serial_source.cpp
  src/linux_i2c_bus.cpp
  src/mpu9250.cpp
)
add_library(imucal::hardware ALIAS imucal_hardware)
target_include_directories(imucal_hardware PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(imucal_hardware PUBLIC imucal::estimator)
imucal_configure_target(imucal_hardware)

imucal_install_library(imucal_hardware hardware)
