# The Debian package: `cpack -G DEB` in the build folder makes imucal_<version>_amd64.deb with
# everything `cmake --install` puts in the prefix (/usr here): the tool, the libraries and
# headers, the CMake and pkg-config files, the IDL, the man pages and the systemd unit.
set(CPACK_PACKAGE_NAME imucal)
set(CPACK_PACKAGE_VENDOR "imucal")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "IMU calibration tool, libraries and DDS calibration service")
set(CPACK_PACKAGE_DESCRIPTION
    "imucal calibrates 9-DOF IMUs (accelerometer, gyroscope, magnetometer): offline fits of
recorded tumbles, gyro characterisation, online estimators, readers of serial and I2C devices,
and a service (imucal run, systemd unit imucal@.service) that publishes the calibration over
Cyclone DDS. Also the static libraries, headers, CMake and pkg-config files and the IDL.")
set(CPACK_PACKAGE_CONTACT "imucal maintainers <maintainers@users.noreply.imucal.example>")
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)      # imucal_<version>_<arch>.deb
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)       # Depends: from the binaries (dpkg-shlibdeps)
# What the headers and the CMake package need (the tool runs without them), gnuplot for
# `imucal report` and openssl for `imucal security init`.
if(IMUCAL_WITH_DDS)
  set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "libeigen3-dev (>= 3.4), cyclonedds-dev, gnuplot-nox, openssl")
else()
  set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "libeigen3-dev (>= 3.4)")
endif()
include(CPack)
