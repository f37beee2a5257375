# Tests of simulation/ are registered here with imucal_add_test().
imucal_add_test(simulation_tests
  SOURCES test_tumble.cpp test_attitudes.cpp test_ellipse2d.cpp
  LIBS imucal::simulation)
