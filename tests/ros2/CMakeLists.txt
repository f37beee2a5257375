# ROS 2 interoperability (issue 19, docs/ros2.md), tested without ROS: peers built from the
# reference transcription of the ROS message types, ../shared/ros2/ros2_msgs.idl, run as their
# own processes next to `imucal` (they cannot share one with imucal::transport: both define the
# C types of sensor_msgs::msg::dds_::Imu_). Without that file the peers are not built and the
# tests that need them skip (IMUCAL_ROS2_REFERENCE=0).
# Every peer creates its domain with the project's loopback configuration (IMUCAL_LOOPBACK_XML_FILE).
# Domains: 170..179 the published topics (`run --ros`), 180..189 the ros2: source.
find_package(CycloneDDS REQUIRED)
set(IMUCAL_ROS2_REFERENCE_IDL "${PROJECT_SOURCE_DIR}/../shared/ros2/ros2_msgs.idl" CACHE FILEPATH
    "Reference IDL of the ROS 2 IMU message types (tests skip where it is absent)")
set(IMUCAL_ROS2_PEERS)
if(EXISTS "${IMUCAL_ROS2_REFERENCE_IDL}")
  set(IMUCAL_ROS2_REFERENCE 1)
  idlc_generate(TARGET ros2_reference_idl FILES "${IMUCAL_ROS2_REFERENCE_IDL}")
  # imucal_add_ros2_peer(<name> <sources...>): a peer process on the reference types only.
  function(imucal_add_ros2_peer name)
    add_executable(${name} ${ARGN})
    target_link_libraries(${name} PRIVATE ros2_reference_idl CycloneDDS::ddsc)
    target_compile_definitions(${name} PRIVATE
      IMUCAL_LOOPBACK_XML_FILE="${PROJECT_SOURCE_DIR}/config/cyclonedds-loopback.xml")
    set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  endfunction()
else()
  set(IMUCAL_ROS2_REFERENCE 0)
  message(STATUS "imucal: ${IMUCAL_ROS2_REFERENCE_IDL} not found; the ROS 2 interoperability tests will skip")
endif()

# --- the published topics (imucal run --ros) ---
# ros_ref_listener: a ROS 2 subscriber of Imu and MagneticField on the reference types (JSON lines).
if(IMUCAL_ROS2_REFERENCE)
  imucal_add_ros2_peer(ros_ref_listener ros_ref_listener.cpp)
endif()
find_package(nlohmann_json 3.10 REQUIRED)
# `imucal run --ros` against the listener (domains 170, 171); skips without the reference IDL.
imucal_add_test(ros2_out_tests
  SOURCES test_ros_out.cpp
  LIBS imucal::transport nlohmann_json::nlohmann_json)
target_compile_definitions(ros2_out_tests PRIVATE IMUCAL_ROS2_REFERENCE=${IMUCAL_ROS2_REFERENCE}
  IMUCAL_TEST_BINARY_DIR="${CMAKE_BINARY_DIR}/tests")
add_dependencies(ros2_out_tests imucal)
if(IMUCAL_ROS2_REFERENCE)
  add_dependencies(ros2_out_tests ros_ref_listener)
endif()
# RosSink in one process (domains 172, 173): what is published when, covariances, bounded state.
imucal_add_test(ros2_sink_tests
  SOURCES test_ros_sink.cpp
  LIBS imucal::transport imucal::service)
# Calibration.msg against idl/ros2.idl field by field, and the bytes a RosCalibrationWriter sends
# against a CDR encoding driven by the .msg (domain 174).
imucal_add_test(ros2_msg_fields_tests
  SOURCES test_ros_msg_fields.cpp
  LIBS imucal::transport imucal_idl CycloneDDS::ddsc)
target_compile_definitions(ros2_msg_fields_tests PRIVATE IMUCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# --- the ros2: source ---
# A ROS 2 driver on the reference types (ros_ref_talker) into `imucal run/record --source ros2:`.
if(IMUCAL_ROS2_REFERENCE)
  imucal_add_ros2_peer(ros_ref_talker ros_ref_talker.cpp)
endif()
find_package(nlohmann_json 3.10 REQUIRED)
imucal_add_test(ros2_source_tests
  SOURCES test_ros_in.cpp
  LIBS imucal::simulation imucal::estimator nlohmann_json::nlohmann_json)
target_compile_definitions(ros2_source_tests PRIVATE
  IMUCAL_ROS2_REFERENCE=${IMUCAL_ROS2_REFERENCE} IMUCAL_TEST_BINARY_DIR="${CMAKE_BINARY_DIR}/tests")
add_dependencies(ros2_source_tests imucal)
if(IMUCAL_ROS2_REFERENCE)
  add_dependencies(ros2_source_tests ros_ref_talker)
endif()
