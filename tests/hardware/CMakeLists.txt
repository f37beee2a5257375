# Tests of hardware/ are registered here with imucal_add_test().
imucal_add_test(hardware_tests
  SOURCES test_sample_csv.cpp test_real_logs.cpp
  LIBS imucal::hardware)
imucal_add_test(hardware_source_tests
  SOURCES test_serial_source.cpp test_mpu9250.cpp test_replay.cpp
  LIBS imucal::hardware)
