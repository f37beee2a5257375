# The imucal command line: where estimator, simulation and hardware meet.
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)

add_executable(imucal
  main.cpp
  input.cpp
  json_io.cpp
  calibrate.cpp
  cmd_calibrate.cpp
  cmd_simulate.cpp
  cmd_fit2d.cpp
  cmd_two_point.cpp
  cmd_gyro.cpp
  gyro_timing.cpp
  online.cpp
  sources.cpp
  cmd_record.cpp
  cmd_echo.cpp
  simulate_publish.cpp
  progress.cpp
  cmd_report.cpp
  report/plot.cpp
  report/html.cpp
  report/trace_file.cpp
  report/sections.cpp
  state_file.cpp
  service.cpp
  cmd_run.cpp
  dds_sink.cpp
)
target_link_libraries(imucal PRIVATE imucal::estimator imucal::simulation imucal::hardware
  imucal::transport
  CLI11::CLI11 nlohmann_json::nlohmann_json)
imucal_configure_target(imucal)
imucal_use_tcmalloc(imucal)

imucal_install_program(imucal)
imucal_add_man_pages(imucal)
