# Tests of app/ are registered here with imucal_add_test().
