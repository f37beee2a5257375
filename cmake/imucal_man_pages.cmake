# cmake -DPROGRAM=<path> -DHELP2MAN=<path> -DOUT_DIR=<dir> -DSTAMP=<file> -P imucal_man_pages.cmake
# Writes <name>.1 from `<program> --help` and <name>-<command>.1 from `<program> <command> --help`
# for every command listed under "SUBCOMMANDS:" in the program's help (CLI11's format).
get_filename_component(name ${PROGRAM} NAME)
file(REMOVE_RECURSE ${OUT_DIR})
file(MAKE_DIRECTORY ${OUT_DIR})
execute_process(COMMAND ${PROGRAM} --help OUTPUT_VARIABLE help RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${PROGRAM} --help failed (${rc})")
endif()

# The commands: the first word of each indented line after the SUBCOMMANDS heading.
string(REGEX REPLACE "^.*\n[Ss][Uu][Bb][Cc][Oo][Mm][Mm][Aa][Nn][Dd][Ss]:[^\n]*\n" "" listing "${help}")
string(REPLACE ";" "," listing "${listing}")  # a CMake list separator in a description
string(REPLACE "\n" ";" lines "${listing}")
set(commands "")
foreach(line IN LISTS lines)
  if(NOT line MATCHES "^  +([A-Za-z0-9][A-Za-z0-9_-]*) +(.*)$")
    break()
  endif()
  set(command ${CMAKE_MATCH_1})
  list(APPEND commands ${command})
  # The page's NAME line: the description up to its first ':' or ',', without parentheses.
  string(REGEX REPLACE " *[(][^)]*[)]" "" what "${CMAKE_MATCH_2}")
  string(REGEX REPLACE "[:,].*$" "" what "${what}")
  string(STRIP "${what}" what_${command})
endforeach()
if(NOT commands)
  message(FATAL_ERROR "no commands found in `${name} --help`:\n${help}")
endif()

# help2man names the page after the executable: a command's page is retitled <name>-<command>.
function(man page help_option what)
  set(out ${OUT_DIR}/${page}.1)
  execute_process(COMMAND ${HELP2MAN} --no-info --section=1 --name=${what}
                          --help-option=${help_option} --version-option=--version
                          --output=${out} ${PROGRAM}
                  RESULT_VARIABLE rc ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "help2man for ${page}: ${err}")
  endif()
  if(NOT page STREQUAL name)
    file(READ ${out} text)
    string(TOUPPER "${name}" upper)
    string(TOUPPER "${page}" page_upper)
    string(REPLACE ".TH ${upper} " ".TH ${page_upper} " text "${text}")
    string(REPLACE ".SH NAME\n${name} \\-" ".SH NAME\n${page} \\-" text "${text}")
    file(WRITE ${out} "${text}")
  endif()
endfunction()

man(${name} --help "calibrate 9-DOF IMUs (accelerometer, gyroscope, magnetometer)")
foreach(command IN LISTS commands)
  man(${name}-${command} "${command} --help" "${what_${command}}")
endforeach()
file(TOUCH ${STAMP})
