# Tests of service/: the service, its state file and the run loop in process (no DDS).
find_package(nlohmann_json 3.10 REQUIRED)
imucal_add_test(service_tests
  SOURCES test_service.cpp test_service_gate.cpp test_service_temperature.cpp test_state_compact.cpp
  LIBS imucal::service imucal::simulation imucal::hardware nlohmann_json::nlohmann_json)

# The time pairing of the ros2: source (service/imu_mag_pairer.hpp), without DDS.
imucal_add_test(service_pairer_tests
  SOURCES test_imu_mag_pairer.cpp
  LIBS imucal::service)

# The hot standby's version rule and the shards (service/shard.hpp), without DDS.
imucal_add_test(service_standby_tests
  SOURCES test_service_standby.cpp
  LIBS imucal::service imucal::simulation)
