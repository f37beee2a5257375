# Tests of estimator/ are registered here with imucal_add_test().
imucal_add_test(estimator_basic_tests SOURCES test_ellipse2d.cpp test_naive.cpp test_statistics.cpp test_calibration.cpp
  LIBS imucal::estimator)
imucal_add_test(estimator_ellipsoid_tests SOURCES test_ellipsoid.cpp LIBS imucal::estimator imucal::simulation)
imucal_add_test(estimator_gyro_tests SOURCES test_stillness.cpp test_gyro_filter.cpp LIBS imucal::estimator imucal::simulation)
imucal_add_test(estimator_online_tests SOURCES test_online_ellipsoid.cpp LIBS imucal::estimator imucal::simulation)
# The online pipeline (ellipsoids and the gyro filter together) on simulated streams.
imucal_add_test(estimator_online_pipeline_tests SOURCES test_online_pipeline.cpp LIBS imucal::estimator imucal::simulation)
imucal_add_test(estimator_gyro_characterisation_tests SOURCES test_gyro_characterisation.cpp test_static_segments.cpp LIBS imucal::estimator imucal::simulation)
imucal_add_test(estimator_so3_tests SOURCES test_so3.cpp LIBS imucal::estimator)
# The gyro bias over temperature (model, decorrelation, the ramp through the pipeline).
imucal_add_test(estimator_gyro_temperature_tests SOURCES test_gyro_temperature.cpp LIBS imucal::estimator imucal::simulation)
# The online ellipsoids on real recordings (../shared/data/real; skipped where absent) and the
# words of a refusal (issue 18).
imucal_add_test(estimator_online_real_tests SOURCES test_online_ellipsoid_real.cpp
  LIBS imucal::estimator imucal::hardware)
# The World Magnetic Model (issue 20): NOAA's test values and coefficient file from
# ../shared/data/wmm (skipped where absent), the shipped copy data/wmm/WMM2025.COF.
imucal_add_test(estimator_wmm_tests SOURCES test_wmm.cpp LIBS imucal::estimator)
target_compile_definitions(estimator_wmm_tests PRIVATE IMUCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  IMUCAL_WMM_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared/data/wmm")
