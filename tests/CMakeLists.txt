# Tests: every tests/<module>/<name>_test.cc is one GoogleTest executable; each TEST(Suite, Case)
# is registered with CTest as "<module>/<Suite>.<Case>" (the module/what_it_checks naming).
include(GoogleTest)

# spinaxis_test(<module> <source>): the one helper that adds a test executable.
function(spinaxis_test module source)
  get_filename_component(name "${source}" NAME_WE)
  set(target "${module}_${name}")
  add_executable(${target} "${source}")
  target_link_libraries(${target} PRIVATE spinaxis_estimator GTest::gtest GTest::gtest_main)
  target_compile_definitions(${target} PRIVATE
      SPINAXIS_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
      SPINAXIS_SOURCE_DIR="${SPINAXIS_SOURCE_DIR}")
  gtest_discover_tests(${target} TEST_PREFIX "${module}/" DISCOVERY_TIMEOUT 60
                       PROPERTIES TIMEOUT 300)
endfunction()

foreach(module models problems estimator tools)
  file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${module}/*_test.cc")
  foreach(source ${sources})
    spinaxis_test(${module} ${source})
  endforeach()
endforeach()

# Command-line tests (real inputs, and inputs that must fail) live in tests/tools/cli_tests.cmake.
# Further groups (one file per command family) in tests/tools/*_cli_tests.cmake use its function.
if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/tools/cli_tests.cmake")
  include("${CMAKE_CURRENT_SOURCE_DIR}/tools/cli_tests.cmake")
  file(GLOB SPINAXIS_CLI_GROUPS CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/tools/*_cli_tests.cmake")
  foreach(group ${SPINAXIS_CLI_GROUPS})
    include("${group}")
  endforeach()
endif()
