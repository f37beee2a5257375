find_package(GTest REQUIRED)
include(GoogleTest)

# Real third-party recordings live outside the repository (their licences forbid redistribution);
# tests that read them skip when the folder is absent.
set(IMUCAL_REAL_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data/real" CACHE PATH
    "Folder of the real recordings used as test fixtures (tests skip where it is absent)")

add_library(imucal_test_support INTERFACE)
target_include_directories(imucal_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_compile_definitions(imucal_test_support INTERFACE
  IMUCAL_REAL_DATA_DIR="${IMUCAL_REAL_DATA_DIR}"
  IMUCAL_BINARY_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
target_link_libraries(imucal_test_support INTERFACE GTest::gtest GTest::gtest_main)

# imucal_add_test(<name> SOURCES <files...> LIBS <targets...>)
function(imucal_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} imucal_test_support)
  imucal_configure_target(${name})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

add_subdirectory(estimator)
add_subdirectory(simulation)
add_subdirectory(hardware)
add_subdirectory(service)
if(IMUCAL_WITH_DDS)  # the imucal command line and the DDS tests
  add_subdirectory(transport)
  add_subdirectory(app)
  add_subdirectory(ros2)
  add_subdirectory(install)
  add_subdirectory(docs)  # docs/lab.md run on the real recordings (LabDoc)
endif()
add_subdirectory(fuzz)
