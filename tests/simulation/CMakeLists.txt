# Tests of simulation/ are registered here with imucal_add_test().
