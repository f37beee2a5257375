# imucal::transport (issue 4): in-process DDS tests, each on its own domain (100..129) with the
# embedded loopback configuration, and cross-process CLI tests of echo and simulate --publish.
find_package(CycloneDDS REQUIRED)
imucal_add_test(transport_tests
  SOURCES test_transport.cpp
  LIBS imucal::transport CycloneDDS::ddsc)
target_compile_definitions(transport_tests PRIVATE IMUCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# A publisher of known params that stays alive (the TRANSIENT_LOCAL history is the writer's).
add_executable(publish_params_helper publish_params_helper.cpp)
target_link_libraries(publish_params_helper PRIVATE imucal::transport)
imucal_configure_target(publish_params_helper)
set_target_properties(publish_params_helper PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)

find_package(nlohmann_json 3.10 REQUIRED)
imucal_add_test(transport_cli_tests
  SOURCES test_cli_dds.cpp
  LIBS imucal::transport imucal::simulation nlohmann_json::nlohmann_json)
target_compile_definitions(transport_cli_tests PRIVATE IMUCAL_TEST_BINARY_DIR="${CMAKE_BINARY_DIR}/tests")
add_dependencies(transport_cli_tests imucal publish_params_helper)

# runDdsLoop in process (transport/src/service_bridge.cpp): every raw sample once, in order, on
# either path.
imucal_add_test(transport_service_bridge_tests
  SOURCES test_service_bridge.cpp
  LIBS imucal::transport imucal::service imucal::simulation)

# A local writer of raw samples that RawWriter refuses (issue 17): the IDL struct through
# dds_write, so the test can send empty and non-UTF-8 sensor ids and huge values to `imucal run`.
add_executable(raw_writer_helper raw_writer_helper.cpp)
target_link_libraries(raw_writer_helper PRIVATE imucal::transport imucal_idl CycloneDDS::ddsc)
imucal_configure_target(raw_writer_helper)
set_target_properties(raw_writer_helper PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
imucal_add_test(transport_run_input_tests
  SOURCES test_run_dds_input.cpp
  LIBS imucal::transport)
target_compile_definitions(transport_run_input_tests PRIVATE IMUCAL_TEST_BINARY_DIR="${CMAKE_BINARY_DIR}/tests")
add_dependencies(transport_run_input_tests imucal raw_writer_helper)

# The ROS 2 endpoints (transport/ros.hpp) in one process; the idlc structs of idl/ros2.idl check
# the wire itself.
imucal_add_test(transport_ros_tests
  SOURCES test_ros.cpp
  LIBS imucal::transport imucal_idl CycloneDDS::ddsc)

# The ros2: source (transport/ros_source.hpp) in one process: conversion, pairing, bad input.
imucal_add_test(transport_ros_source_tests
  SOURCES test_ros_source.cpp
  LIBS imucal::transport)

# DDS Security (issue 21, docs/security.md): the composed configuration, and cross-process tests
# of `imucal security init` folders on loopback (domains 152..156, 164). The helper creates one
# writer with a role's identity (or none), or publishes forged params.
add_executable(secure_endpoint_helper secure_endpoint_helper.cpp)
target_link_libraries(secure_endpoint_helper PRIVATE imucal::transport)
imucal_configure_target(secure_endpoint_helper)
set_target_properties(secure_endpoint_helper PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
find_package(nlohmann_json 3.10 REQUIRED)
imucal_add_test(transport_security_tests
  SOURCES test_security.cpp
  LIBS imucal::transport nlohmann_json::nlohmann_json)
target_compile_definitions(transport_security_tests PRIVATE IMUCAL_TEST_BINARY_DIR="${CMAKE_BINARY_DIR}/tests"
  IMUCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(transport_security_tests imucal secure_endpoint_helper)
# The per-sample path of run --source dds allocates nothing in steady state (issue 21): its own
# binary, since tests/support/allocation_counter.hpp replaces the global operator new.
imucal_add_test(transport_hot_path_tests
  SOURCES test_hot_path_allocations.cpp
  LIBS imucal::transport imucal::service imucal::simulation)
# The hot standby and the shards across processes (issue 21, docs/standby.md): kill -9 of the
# primary, two shards of 40 sensors. Domains 165..179.
imucal_add_test(transport_standby_tests
  SOURCES test_standby_dds.cpp
  LIBS imucal::transport imucal::service)
target_compile_definitions(transport_standby_tests PRIVATE IMUCAL_TEST_BINARY_DIR="${CMAKE_BINARY_DIR}/tests")
add_dependencies(transport_standby_tests imucal)
