# Install and export, one helper per concern. Each library's CMakeLists.txt ends with
# imucal_install_library(<target> <export-name>); app/ with imucal_install_program(imucal); the
# top level calls imucal_install_package() once, after the last library.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(IMUCAL_CMAKE_INSTALL_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/imucal)
set(IMUCAL_DATA_INSTALL_DIR ${CMAKE_INSTALL_DATADIR}/imucal)

# imucal_install_library(<target> <export-name>): the static library, its public headers (the
# include/ folder beside its CMakeLists.txt) and the exported target imucal::<export-name>.
function(imucal_install_library target export_name)
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${export_name})
  get_target_property(dir ${target} SOURCE_DIR)
  install(TARGETS ${target} EXPORT imucalTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
          INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(DIRECTORY ${dir}/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  # In dependency order (a library after the ones it needs): imucal.pc links them reversed.
  set_property(GLOBAL APPEND PROPERTY IMUCAL_INSTALLED_LIBRARIES ${target})
endfunction()

# imucal_install_program(<target>): an executable into bin/.
function(imucal_install_program target)
  install(TARGETS ${target} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endfunction()

# imucal_install_with_prefix(<template> <destination> [RENAME <name>]): installs a file in which
# @IMUCAL_PREFIX@ becomes the prefix *at install time* (cmake --install --prefix, or /usr when
# cpack stages the .deb), so the same build serves every prefix. Other @VAR@s are substituted at
# configure time. The install-time copy goes to a folder per destination, so that two installs
# of one build to different prefixes at once (the install test and cpack) do not share a file.
function(imucal_install_with_prefix template destination)
  cmake_parse_arguments(ARG "" "RENAME" "" ${ARGN})
  get_filename_component(name ${template} NAME)
  string(REGEX REPLACE "\\.in$" "" name ${name})
  if(ARG_RENAME)
    set(name ${ARG_RENAME})
  endif()
  set(IMUCAL_PREFIX "@IMUCAL_PREFIX@")  # kept for the install-time pass
  set(stage ${CMAKE_CURRENT_BINARY_DIR}/install-time/${name}.in)
  configure_file(${template} ${stage} @ONLY)
  install(CODE "
    set(IMUCAL_PREFIX \"\${CMAKE_INSTALL_PREFIX}\")
    string(MD5 where \"\$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}\")
    configure_file(\"${stage}\" \"${CMAKE_CURRENT_BINARY_DIR}/install-time/\${where}/${name}\" @ONLY)
    file(INSTALL DESTINATION \"\${CMAKE_INSTALL_PREFIX}/${destination}\" TYPE FILE
         FILES \"${CMAKE_CURRENT_BINARY_DIR}/install-time/\${where}/${name}\")")
endfunction()

# lib/cmake/imucal/: imucalTargets.cmake (namespace imucal::), imucalConfig.cmake and
# imucalConfigVersion.cmake. SameMinorVersion: before 1.0 a minor release may change the API
# (0.2 → 0.3 is a break, 0.2.0 → 0.2.1 is not), so find_package(imucal 0.2) accepts 0.2.x only.
function(imucal_install_cmake_package)
  install(EXPORT imucalTargets NAMESPACE imucal:: FILE imucalTargets.cmake
          DESTINATION ${IMUCAL_CMAKE_INSTALL_DIR})
  set(IMUCAL_IDL_INSTALL_DIR ${IMUCAL_DATA_INSTALL_DIR}/idl)
  configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/imucalConfig.cmake.in
    ${PROJECT_BINARY_DIR}/package/imucalConfig.cmake
    INSTALL_DESTINATION ${IMUCAL_CMAKE_INSTALL_DIR}
    PATH_VARS IMUCAL_IDL_INSTALL_DIR)
  write_basic_package_version_file(${PROJECT_BINARY_DIR}/package/imucalConfigVersion.cmake
    VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
  install(FILES ${PROJECT_BINARY_DIR}/package/imucalConfig.cmake
                ${PROJECT_BINARY_DIR}/package/imucalConfigVersion.cmake
          DESTINATION ${IMUCAL_CMAKE_INSTALL_DIR})
endfunction()

# lib/pkgconfig/imucal.pc: every installed library, dependents first (static libraries).
function(imucal_install_pkgconfig)
  get_property(libraries GLOBAL PROPERTY IMUCAL_INSTALLED_LIBRARIES)
  list(REVERSE libraries)
  set(IMUCAL_PC_LIBS "")
  foreach(target IN LISTS libraries)
    get_target_property(name ${target} OUTPUT_NAME)
    if(NOT name)
      set(name ${target})
    endif()
    string(APPEND IMUCAL_PC_LIBS " -l${name}")
  endforeach()
  set(IMUCAL_PC_REQUIRES "eigen3 >= 3.4")
  if(IMUCAL_WITH_DDS)
    string(APPEND IMUCAL_PC_REQUIRES ", CycloneDDS")
  endif()
  imucal_install_with_prefix(${PROJECT_SOURCE_DIR}/cmake/imucal.pc.in ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
endfunction()

# share/imucal/idl/: imucal.idl and the C that idlc generates from it (imucal.h, and imucal.c
# with the type descriptors), so a subscriber needs nothing else.
function(imucal_install_idl idl_target)
  get_target_property(generated ${idl_target} INTERFACE_SOURCES)
  install(FILES ${PROJECT_SOURCE_DIR}/idl/imucal.idl ${generated}
          DESTINATION ${IMUCAL_DATA_INSTALL_DIR}/idl)
endfunction()

# The systemd unit (lib/systemd/system/, not multiarch) and the examples: the loopback Cyclone
# configuration, the unit's environment file and a device drop-in.
# The unit's ExecStart names /usr/bin/imucal (the .deb's path); an install elsewhere gets its own.
function(imucal_install_service_files)
  set(unit ${PROJECT_SOURCE_DIR}/packaging/imucal@.service)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${unit})
  file(READ ${unit} text)
  string(REPLACE "/usr/bin/imucal" "@IMUCAL_PREFIX@/${CMAKE_INSTALL_BINDIR}/imucal" text "${text}")
  file(WRITE ${PROJECT_BINARY_DIR}/package/imucal@.service.in "${text}")
  imucal_install_with_prefix(${PROJECT_BINARY_DIR}/package/imucal@.service.in lib/systemd/system)
  install(FILES ${PROJECT_SOURCE_DIR}/config/cyclonedds-loopback.xml
                ${PROJECT_SOURCE_DIR}/packaging/imucal.env.example
                ${PROJECT_SOURCE_DIR}/packaging/device.conf.example
          DESTINATION ${IMUCAL_DATA_INSTALL_DIR}/examples)
endfunction()

# share/imucal/wmm/: NOAA's World Magnetic Model coefficients (public domain, data/wmm/README.md),
# which `imucal field` and --location read.
function(imucal_install_wmm)
  install(FILES ${PROJECT_SOURCE_DIR}/data/wmm/WMM2025.COF ${PROJECT_SOURCE_DIR}/data/wmm/README.md
          DESTINATION ${IMUCAL_DATA_INSTALL_DIR}/wmm)
endfunction()

function(imucal_install_package)
  imucal_install_cmake_package()
  imucal_install_pkgconfig()
  if(IMUCAL_WITH_DDS)
    imucal_install_idl(imucal_idl)
    imucal_install_service_files()
    imucal_install_wmm()
  endif()
endfunction()
