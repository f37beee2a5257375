# imucal::transport: the topics of idl/imucal.idl over Cyclone DDS (C API behind a small RAII
# layer), the conversions between the estimator vocabulary and the IDL structs, and the service's bridge
# to DDS (DdsSink, runDdsLoop): the one place where the service meets DDS.
find_package(CycloneDDS REQUIRED)

idlc_generate(TARGET imucal_idl FILES ${PROJECT_SOURCE_DIR}/idl/imucal.idl ${PROJECT_SOURCE_DIR}/idl/ros2.idl)

# The loopback configuration is compiled in, so an installed binary has it too.
set(IMUCAL_LOOPBACK_XML ${PROJECT_SOURCE_DIR}/config/cyclonedds-loopback.xml)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${IMUCAL_LOOPBACK_XML})
file(READ ${IMUCAL_LOOPBACK_XML} IMUCAL_LOOPBACK_XML_TEXT)
configure_file(src/loopback_config.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/loopback_config.hpp @ONLY)

add_library(imucal_transport
  src/error.cpp
  src/participant.cpp
  src/security.cpp
  src/endpoints.cpp
  src/instance_gate.cpp
  src/ros_endpoints.cpp
  src/ros_bridge.cpp
  src/ros_source.cpp
  src/service_bridge.cpp
  src/standby.cpp
)
add_library(imucal::transport ALIAS imucal_transport)
target_include_directories(imucal_transport
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(imucal_transport
  PUBLIC imucal::estimator imucal::service
  PRIVATE $<BUILD_INTERFACE:imucal_idl> CycloneDDS::ddsc)  # imucal.c is compiled in
imucal_configure_target(imucal_transport)

imucal_install_library(imucal_transport transport)
