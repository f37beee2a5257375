# A project of its own that uses the *installed* imucal (nothing from its source tree):
#   cmake -S examples/consumer -B consumer-build -DCMAKE_PREFIX_PATH=<imucal's prefix>
#   cmake --build consumer-build
#   consumer-build/consumer_online samples.csv
#   CYCLONEDDS_URI=file://<prefix>/share/imucal/examples/cyclonedds-loopback.xml \
#     consumer-build/consumer_params --domain 0 --count 3
cmake_minimum_required(VERSION 3.25)
project(imucal_consumer LANGUAGES CXX)

find_package(imucal 0.2 CONFIG REQUIRED)

# (a) The online estimator in process, over a sample file: imucal::estimator and ::hardware.
add_executable(consumer_online consumer_online.cpp)
target_link_libraries(consumer_online PRIVATE imucal::hardware imucal::estimator)
target_compile_features(consumer_online PRIVATE cxx_std_20)

# The same program linked through pkg-config alone (imucal.pc), when pkg-config is there.
find_package(PkgConfig QUIET)
if(PKG_CONFIG_FOUND)
  pkg_check_modules(IMUCAL_PC IMPORTED_TARGET imucal>=0.2)
  if(IMUCAL_PC_FOUND)
    add_executable(consumer_online_pc consumer_online.cpp)
    target_link_libraries(consumer_online_pc PRIVATE PkgConfig::IMUCAL_PC)
    target_compile_features(consumer_online_pc PRIVATE cxx_std_20)
  else()
    message(WARNING "pkg-config does not find imucal (PKG_CONFIG_PATH=<prefix>/lib/pkgconfig)")
  endif()
endif()

# (b) A subscriber of imucal/params with the installed IDL's generated C and the Cyclone DDS C
# API, only when the installed imucal has DDS.
if(imucal_WITH_DDS)
  enable_language(C)
  add_executable(consumer_params consumer_params.cpp ${imucal_IDL_DIR}/imucal.c)
  target_include_directories(consumer_params PRIVATE ${imucal_IDL_DIR})
  target_link_libraries(consumer_params PRIVATE CycloneDDS::ddsc)
  target_compile_features(consumer_params PRIVATE cxx_std_20)
endif()
