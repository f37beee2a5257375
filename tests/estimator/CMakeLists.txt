# Tests of estimator/ are registered here with imucal_add_test().
