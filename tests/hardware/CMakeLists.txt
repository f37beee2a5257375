# Tests of hardware/ are registered here with imucal_add_test().
imucal_add_test(hardware_tests
  SOURCES test_sample_csv.cpp test_real_logs.cpp
  LIBS imucal::hardware)
