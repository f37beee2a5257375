# Issue 20: docs/lab.md, the student's walk through the lab on the real recordings. LabDoc runs every
# "$ imucal ..." command of the doc (with its "$ R=" and "$ mkdir" setup lines) in a temporary folder
# laid out as the repository, and checks each exit code (0 unless marked "# exits N") and that the
# output the doc shows is what the command prints. Skipped (77) where the recordings are absent.
# docs/lab.md is written from lab.md.in here by update_lab_doc.py (it runs the commands and pastes
# their output, trimmed as the template says): edit the template, run it, check the prose's numbers.
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  add_test(NAME LabDoc
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_lab_doc.py
                   ${PROJECT_SOURCE_DIR}/docs/lab.md $<TARGET_FILE_DIR:imucal> ${IMUCAL_REAL_DATA_DIR})
  set_tests_properties(LabDoc PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
else()
  message(STATUS "LabDoc (docs/lab.md) not registered: no Python 3 interpreter")
endif()
