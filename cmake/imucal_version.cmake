# The version of the build, in one generated header: imucal/version.hpp (namespace imucal:
# kVersion, kVersionMajor/Minor/Patch from project(), kGitRevision from `git describe --always
# --dirty` at configure time, empty when the source is not a git checkout). The service and
# transport stamp files and messages with it, so it is part of imucal::estimator's public
# include directories and installed with the headers.
function(imucal_add_version_header target)
  set(IMUCAL_GIT_REVISION "")
  find_package(Git QUIET)
  if(GIT_FOUND)
    execute_process(COMMAND ${GIT_EXECUTABLE} -C ${PROJECT_SOURCE_DIR} describe --always --dirty
                    OUTPUT_VARIABLE revision RESULT_VARIABLE rc ERROR_QUIET
                    OUTPUT_STRIP_TRAILING_WHITESPACE)
    if(rc EQUAL 0)
      set(IMUCAL_GIT_REVISION "${revision}")
    endif()
  endif()
  set(IMUCAL_GIT_SUFFIX "")
  if(IMUCAL_GIT_REVISION)
    set(IMUCAL_GIT_SUFFIX " (git ${IMUCAL_GIT_REVISION})")
  endif()
  set(dir ${PROJECT_BINARY_DIR}/generated/version)
  configure_file(${PROJECT_SOURCE_DIR}/cmake/version.hpp.in ${dir}/imucal/version.hpp @ONLY)
  target_include_directories(${target} PUBLIC $<BUILD_INTERFACE:${dir}>)
  install(FILES ${dir}/imucal/version.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/imucal)
endfunction()
