# Tests of simulation/ are registered here with imucal_add_test().
imucal_add_test(simulation_tests
  SOURCES test_tumble.cpp test_attitudes.cpp test_ellipse2d.cpp test_scenario.cpp
  LIBS imucal::simulation)

# Manual measurement, not a test: a 24-hour scenario stream at 100 Hz (8.64 million samples),
# its run time and its memory. Run: build/tests/scenario_stream_24h [hours] [rate_hz]
add_executable(scenario_stream_24h scenario_stream_24h.cpp)
target_link_libraries(scenario_stream_24h PRIVATE imucal::simulation)
imucal_configure_target(scenario_stream_24h)
set_target_properties(scenario_stream_24h PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
