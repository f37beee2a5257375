# Man pages made at build time by help2man from the program's own --help: <program>.1 and one
# <program>-<command>.1 per subcommand (cmake/imucal_man_pages.cmake reads the subcommands from
# `<program> --help`, so a new command gets its page without an edit here), installed to
# share/man/man1. Without help2man the build goes on without them and says so.
find_program(IMUCAL_HELP2MAN help2man)

function(imucal_add_man_pages target)
  if(NOT IMUCAL_HELP2MAN)
    message(STATUS "help2man not found (Debian: help2man): no man pages for ${target}")
    return()
  endif()
  set(dir ${CMAKE_CURRENT_BINARY_DIR}/man)
  set(stamp ${dir}/${target}.stamp)
  add_custom_command(OUTPUT ${stamp}
    COMMAND ${CMAKE_COMMAND} -DPROGRAM=$<TARGET_FILE:${target}> -DHELP2MAN=${IMUCAL_HELP2MAN}
            -DOUT_DIR=${dir} -DSTAMP=${stamp}
            -P ${PROJECT_SOURCE_DIR}/cmake/imucal_man_pages.cmake
    DEPENDS ${target} ${PROJECT_SOURCE_DIR}/cmake/imucal_man_pages.cmake
    COMMENT "help2man: man pages of ${target}" VERBATIM)
  add_custom_target(${target}_man ALL DEPENDS ${stamp})
  install(DIRECTORY ${dir}/ DESTINATION ${CMAKE_INSTALL_MANDIR}/man1 FILES_MATCHING PATTERN "*.1")
endfunction()
