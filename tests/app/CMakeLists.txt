# Tests of app/ are registered here with imucal_add_test().
# End-to-end tests of the imucal command line: they run the built executable (IMUCAL_BINARY_DIR)
# and check its exit codes, its output and the files it writes.
find_package(nlohmann_json 3.10 REQUIRED)

imucal_add_test(app_tests
  SOURCES test_cli.cpp
  LIBS imucal::hardware nlohmann_json::nlohmann_json)
add_dependencies(app_tests imucal)
imucal_add_test(app_gyro_tests SOURCES test_cli_gyro.cpp LIBS imucal::hardware nlohmann_json::nlohmann_json)
add_dependencies(app_gyro_tests imucal)
imucal_add_test(app_record_tests SOURCES test_cli_record.cpp LIBS imucal::hardware)
add_dependencies(app_record_tests imucal)
imucal_add_test(app_version_tests SOURCES test_cli_version.cpp LIBS imucal::estimator)
add_dependencies(app_version_tests imucal)

# The online pipeline of app/online.cpp (compiled in) on simulated streams.
imucal_add_test(app_online_pipeline_tests
  SOURCES test_online_pipeline.cpp ${PROJECT_SOURCE_DIR}/app/online.cpp
  LIBS imucal::estimator imucal::simulation)
imucal_add_test(app_report_tests SOURCES test_cli_report.cpp LIBS nlohmann_json::nlohmann_json)
add_dependencies(app_report_tests imucal)

# The service of `imucal run` (app/service.cpp, app/state_file.cpp) in process, and `imucal run`
# end to end (state file, kill -9, signals).
imucal_add_test(app_service_tests
  SOURCES test_service.cpp ${PROJECT_SOURCE_DIR}/app/online.cpp ${PROJECT_SOURCE_DIR}/app/service.cpp
          ${PROJECT_SOURCE_DIR}/app/state_file.cpp
  LIBS imucal::estimator imucal::simulation imucal::hardware nlohmann_json::nlohmann_json)
imucal_add_test(app_run_tests
  SOURCES test_cli_run.cpp ${PROJECT_SOURCE_DIR}/app/online.cpp ${PROJECT_SOURCE_DIR}/app/state_file.cpp
  LIBS imucal::estimator imucal::hardware nlohmann_json::nlohmann_json)
add_dependencies(app_run_tests imucal)
target_compile_definitions(app_run_tests PRIVATE IMUCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
imucal_add_test(app_run_dds_tests SOURCES test_cli_run_dds.cpp LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(app_run_dds_tests PRIVATE IMUCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(app_run_dds_tests imucal)
# runDdsLoop in process (app/dds_sink.cpp): every raw sample once, in order, on either path.
imucal_add_test(app_dds_loop_tests
  SOURCES test_dds_loop.cpp ${PROJECT_SOURCE_DIR}/app/dds_sink.cpp ${PROJECT_SOURCE_DIR}/app/online.cpp
          ${PROJECT_SOURCE_DIR}/app/service.cpp ${PROJECT_SOURCE_DIR}/app/state_file.cpp
  LIBS imucal::estimator imucal::simulation imucal::hardware imucal::transport nlohmann_json::nlohmann_json)
