# The libFuzzer targets' entry points built with the default compiler into a plain driver that
# replays the seed corpus (tests/fuzz/corpus/<target>/): regression tests without clang.
# scripts/fuzz builds the same entry points with clang -fsanitize=fuzzer,address,undefined.
find_package(nlohmann_json 3.10 REQUIRED)
set(fuzz_libs_line_parser imucal::hardware)
set(fuzz_libs_csv_reader imucal::hardware)
set(fuzz_libs_state_reader imucal::service nlohmann_json::nlohmann_json)
set(fuzz_libs_compact_state_reader imucal::service nlohmann_json::nlohmann_json)
set(fuzz_libs_truth_reader imucal_offline)
set(fuzz_libs_params_reader imucal_offline)
foreach(target line_parser csv_reader state_reader compact_state_reader truth_reader params_reader)
  add_executable(fuzz_replay_${target} fuzz_${target}.cpp replay_corpus.cpp)
  target_link_libraries(fuzz_replay_${target} PRIVATE ${fuzz_libs_${target}})
  imucal_configure_target(fuzz_replay_${target})
  set_target_properties(fuzz_replay_${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  add_test(NAME fuzz_corpus_${target}
           COMMAND fuzz_replay_${target} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target})
  set_tests_properties(fuzz_corpus_${target} PROPERTIES TIMEOUT 60)
endforeach()

# The service's DDS input path (Service::update, then a state save and reload): the estimator and
# the service, no DDS.
add_executable(fuzz_replay_service_input fuzz_service_input.cpp replay_corpus.cpp)
target_link_libraries(fuzz_replay_service_input PRIVATE imucal::service)
imucal_configure_target(fuzz_replay_service_input)
set_target_properties(fuzz_replay_service_input PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
add_test(NAME fuzz_corpus_service_input
         COMMAND fuzz_replay_service_input ${CMAKE_CURRENT_SOURCE_DIR}/corpus/service_input)
set_tests_properties(fuzz_corpus_service_input PROPERTIES TIMEOUT 60)
