# app/: the imucal command line. The offline jobs (offline/) and the report (report/) are
# libraries of their own, so the commands stay thin and the tests and studies can link the jobs.
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)

# The offline jobs: calibrate (the lab's table), the params and truth files, gyro segment timing,
# the online trace.
add_library(imucal_offline STATIC
  offline/calibrate.cpp
  offline/json_io.cpp
  offline/params_file.cpp
  offline/gyro_timing.cpp
  offline/online_trace.cpp
  offline/sample_input.cpp
  offline/plane2d.cpp
  offline/progress.cpp
  offline/terminal_text.cpp
)
target_include_directories(imucal_offline PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/offline)
target_link_libraries(imucal_offline PUBLIC imucal::estimator imucal::simulation imucal::hardware
  imucal::service nlohmann_json::nlohmann_json)
imucal_configure_target(imucal_offline)

# imucal report: figures (gnuplot at run time) and the HTML page.
add_library(imucal_report STATIC
  report/plot.cpp
  report/html.cpp
  report/trace_file.cpp
  report/sections.cpp
  report/sections_2d.cpp
  report/gyro_scale_figure.cpp
  report/sections_validation.cpp
)
target_include_directories(imucal_report PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/report)
target_link_libraries(imucal_report PUBLIC imucal_offline)
imucal_configure_target(imucal_report)

add_executable(imucal
  main.cpp
  input.cpp
  cmd_calibrate.cpp
  cmd_simulate.cpp
  cmd_fit2d.cpp
  cmd_two_point.cpp
  cmd_apply.cpp
  cmd_gyro.cpp
  cmd_record.cpp
  cmd_echo.cpp
  simulate_publish.cpp
  cmd_report.cpp
  cmd_run.cpp
  cmd_field.cpp
  cmd_security.cpp
  dds_options.cpp
  cmd_state.cpp
  field_option.cpp
)
target_link_libraries(imucal PRIVATE imucal_offline imucal_report imucal::service imucal::transport
  CLI11::CLI11)
imucal_configure_target(imucal)
# The World Magnetic Model's coefficients (data/wmm/, installed by imucal_install_wmm): the
# installed copy beside the executable first, then the configured prefix's, then the source tree's.
set_property(SOURCE field_option.cpp APPEND PROPERTY COMPILE_DEFINITIONS
  IMUCAL_WMM_SOURCE_FILE="${PROJECT_SOURCE_DIR}/data/wmm/WMM2025.COF"
  IMUCAL_WMM_INSTALLED_FILE="${CMAKE_INSTALL_FULL_DATADIR}/imucal/wmm/WMM2025.COF")
imucal_use_tcmalloc(imucal)

imucal_install_program(imucal)
imucal_add_man_pages(imucal)
