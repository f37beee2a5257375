# Tests of hardware/ are registered here with imucal_add_test().
