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
# Issue 20, item 4: the lab's Part 3 (fit2d on two columns, --truth/--json/--out, short arcs).
imucal_add_test(app_2d_tests SOURCES test_cli_2d.cpp LIBS nlohmann_json::nlohmann_json)
add_dependencies(app_2d_tests imucal)
imucal_add_test(app_record_tests SOURCES test_cli_record.cpp LIBS imucal::hardware)
add_dependencies(app_record_tests imucal)
# The terminal-safe text of app/offline (no executable needed).
imucal_add_test(app_terminal_text_tests SOURCES test_terminal_text.cpp LIBS imucal_offline)
imucal_add_test(app_version_tests SOURCES test_cli_version.cpp LIBS imucal::estimator nlohmann_json::nlohmann_json)
add_dependencies(app_version_tests imucal)

imucal_add_test(app_report_tests SOURCES test_cli_report.cpp LIBS nlohmann_json::nlohmann_json)
add_dependencies(app_report_tests imucal)

# `imucal run` end to end (state file, kill -9, signals).
imucal_add_test(app_run_tests
  SOURCES test_cli_run.cpp
  LIBS imucal::service imucal::hardware nlohmann_json::nlohmann_json)
add_dependencies(app_run_tests imucal)
target_compile_definitions(app_run_tests PRIVATE IMUCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
imucal_add_test(app_run_dds_tests SOURCES test_cli_run_dds.cpp LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(app_run_dds_tests PRIVATE IMUCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(app_run_dds_tests imucal)

# A DDS writer made from the IDL with the Cyclone C API alone (any sensor_id bytes), for the
# echo tests of input that imucal::transport's writers refuse.
find_package(CycloneDDS REQUIRED)
add_executable(raw_params_writer raw_params_writer.cpp)
target_link_libraries(raw_params_writer PRIVATE imucal_idl CycloneDDS::ddsc)
set_target_properties(raw_params_writer PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
add_dependencies(app_run_dds_tests raw_params_writer)
target_compile_definitions(app_run_dds_tests PRIVATE IMUCAL_TEST_BINARY_DIR="${CMAKE_BINARY_DIR}/tests")
# The truth reader in process (app/offline/json_io: hostile documents).
imucal_add_test(app_json_io_tests SOURCES test_json_io.cpp test_params_json.cpp test_params_file.cpp LIBS imucal_offline)
# Issue 18: restarts of the online estimators offline (trace, summary, report) and the outcomes of
# calibrate --method all.
imucal_add_test(app_restart_tests SOURCES test_cli_restarts.cpp
  LIBS imucal::simulation imucal::hardware nlohmann_json::nlohmann_json)
add_dependencies(app_restart_tests imucal)
# Issue 20: the Earth's field. `imucal field` against NOAA's WMM2025 test values (../shared/data/wmm,
# skipped where absent) and the field options of calibrate, demo, two-point and run; the parsers of
# app/field_option.cpp in process.
imucal_add_test(app_field_tests SOURCES test_cli_field.cpp LIBS nlohmann_json::nlohmann_json)
add_dependencies(app_field_tests imucal)
target_compile_definitions(app_field_tests PRIVATE IMUCAL_WMM_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared/data/wmm")
find_package(CLI11 REQUIRED)
imucal_add_test(app_field_option_tests SOURCES test_field_option.cpp ${PROJECT_SOURCE_DIR}/app/field_option.cpp
  LIBS imucal::estimator CLI11::CLI11)
target_include_directories(app_field_option_tests PRIVATE ${PROJECT_SOURCE_DIR}/app)
# Issue 20 item 9: the CSV files imucal writes load in other tools (tests/app/check_csv.py runs
# csv.DictReader, numpy, pandas and Octave where installed).
imucal_add_test(app_csv_tests SOURCES test_cli_csv.cpp LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(app_csv_tests PRIVATE IMUCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(app_csv_tests imucal)
# Issue 20: imucal apply and two-point --out (real recordings skipped where absent).
imucal_add_test(app_apply_tests SOURCES test_cli_apply.cpp LIBS imucal::hardware nlohmann_json::nlohmann_json)
add_dependencies(app_apply_tests imucal)
# Issue 20: calibrate's coverage and weak fits, --split, the Part 7 check, --out checked early.
imucal_add_test(app_calibrate_tests SOURCES test_cli_calibrate.cpp LIBS nlohmann_json::nlohmann_json)
add_dependencies(app_calibrate_tests imucal)
# Issue 21, item 4: the chain across two network namespaces joined by a veth pair (root only;
# skipped otherwise), plain and with DDS Security (docs/deployment.md).
imucal_add_test(app_multihost_tests SOURCES test_multihost.cpp LIBS imucal::simulation nlohmann_json::nlohmann_json)
add_dependencies(app_multihost_tests imucal)

# The compact state (issue 21): `imucal run --state FILE.cbor` and `imucal state show|convert`.
imucal_add_test(app_state_tests SOURCES test_cli_state.cpp LIBS imucal::service nlohmann_json::nlohmann_json)
add_dependencies(app_state_tests imucal)
target_compile_definitions(app_state_tests PRIVATE IMUCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
