# imucal::transport (issue 4): in-process DDS tests, each on its own domain (100..129) with the
# embedded loopback configuration, and cross-process CLI tests of echo and simulate --publish.
find_package(CycloneDDS REQUIRED)
imucal_add_test(transport_tests
  SOURCES test_transport.cpp
  LIBS imucal::transport CycloneDDS::ddsc)
target_compile_definitions(transport_tests PRIVATE IMUCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
