# The installed package (issue 16, items 7-11). install_consume installs *this* build (no rebuild)
# into a temporary prefix, checks it (--version, pkg-config, every exported target), builds
# examples/consumer against it and runs it, and configures -DIMUCAL_WITH_DDS=OFF from scratch
# (built and installed too with IMUCAL_TEST_NO_DDS_BUILD=1). It needs the whole tree built and
# the imucal binary, so it is registered only with DDS. install_deb (IMUCAL_TEST_DEB=1, root)
# packs, installs, runs and removes the .deb. Both install this build: they take turns.
set(expected estimator hardware simulation)
if(TARGET imucal_service)  # until the tree move (service/) is merged
  list(APPEND expected service)
endif()
list(APPEND expected transport)
list(JOIN expected "," expected)

add_test(NAME install_consume
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_install.sh
                 ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR} ${CMAKE_INSTALL_LIBDIR}
                 ${PROJECT_VERSION} ${expected} "${CMAKE_CXX_COMPILER_LAUNCHER}")
set_tests_properties(install_consume PROPERTIES TIMEOUT 1200 RESOURCE_LOCK imucal_install)

add_test(NAME install_deb
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_deb.sh ${PROJECT_BINARY_DIR} ${PROJECT_VERSION})
set_tests_properties(install_deb PROPERTIES TIMEOUT 900 RESOURCE_LOCK imucal_install
                     SKIP_RETURN_CODE 77)
