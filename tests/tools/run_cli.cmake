# Runs one spinaxis command line and checks its exit code and output.
# -DEXE=<spinaxis> -DARGS=<args joined by '|'> -DEXPECT_RC=<n> [-DEXPECT_REGEX=<regex on stdout+stderr>]
# [-DWORKDIR=<dir>] [-DEXPECT_FILE=<file that must exist afterwards>]
if(NOT DEFINED WORKDIR)
  set(WORKDIR ".")
endif()
string(REPLACE "|" ";" args "${ARGS}")
execute_process(COMMAND ${EXE} ${args} WORKING_DIRECTORY ${WORKDIR}
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err TIMEOUT 300)
set(all "${out}${err}")
if(NOT "${rc}" STREQUAL "${EXPECT_RC}")
  message(FATAL_ERROR "exit code ${rc}, expected ${EXPECT_RC}\n--- output ---\n${all}")
endif()
if(DEFINED EXPECT_REGEX AND NOT "${all}" MATCHES "${EXPECT_REGEX}")
  message(FATAL_ERROR "output does not match '${EXPECT_REGEX}'\n--- output ---\n${all}")
endif()
if(DEFINED EXPECT_FILE AND NOT EXISTS "${EXPECT_FILE}")
  message(FATAL_ERROR "expected file ${EXPECT_FILE} was not written\n--- output ---\n${all}")
endif()
message(STATUS "ok: ${all}")
