# The installed package (issue 16, items 7-11), tests that take turns (they install this build):
# - install_consume installs *this* build (no rebuild) into a temporary prefix, checks it
#   (--version, pkg-config, every exported target), builds examples/consumer against it and runs
#   it, and configures -DIMUCAL_WITH_DDS=OFF from scratch (no DDS target). It needs the whole
#   tree built and the imucal binary, so it is registered only with DDS.
# - install_no_dds (opt-in, IMUCAL_TEST_NO_DDS_BUILD=1) builds, installs and consumes that OFF tree.
# - install_deb (opt-in, IMUCAL_TEST_DEB=1, root) packs, installs, runs and removes the .deb.
set(expected estimator hardware simulation service transport)  # the exported imucal::<name>
list(JOIN expected "," expected)

add_test(NAME install_consume
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_install.sh
                 ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR} ${CMAKE_INSTALL_LIBDIR}
                 ${PROJECT_VERSION} ${expected} "${CMAKE_CXX_COMPILER_LAUNCHER}")
set_tests_properties(install_consume PROPERTIES TIMEOUT 1200 RESOURCE_LOCK imucal_install)
# Opt-in: building the libraries again takes minutes on 2 cores.
add_test(NAME install_no_dds
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_install.sh --no-dds-build
                 ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR} ${CMAKE_INSTALL_LIBDIR}
                 ${PROJECT_VERSION} ${expected} "${CMAKE_CXX_COMPILER_LAUNCHER}")
set_tests_properties(install_no_dds PROPERTIES TIMEOUT 1800 SKIP_RETURN_CODE 77)

add_test(NAME install_deb
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_deb.sh ${PROJECT_BINARY_DIR} ${PROJECT_VERSION})
set_tests_properties(install_deb PROPERTIES TIMEOUT 900 RESOURCE_LOCK imucal_install
                     SKIP_RETURN_CODE 77)
