# Command-line tests: real inputs, and inputs that must fail with the right exit code and message.
# spinaxis_cli_test(<name> <expected rc> <regex> <args...>)
function(spinaxis_cli_test name rc regex)
  # Arguments travel to the script joined by '|' (CTest would split a ';' list).
  string(JOIN "|" args_joined ${ARGN})
  add_test(NAME tools/cli.${name}
           COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:spinaxis> "-DARGS=${args_joined}"
                   -DEXPECT_RC=${rc} "-DEXPECT_REGEX=${regex}" -DWORKDIR=${SPINAXIS_SOURCE_DIR}
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/tools/run_cli.cmake)
endfunction()

# env field / moon on the report's site and time (independent values in models tests).
spinaxis_cli_test(env_field_wsmr 0 "\"total_mG\": 5[01][0-9]\\.[0-9]+.*\"inclination_deg\": 6[01]\\."
                  env field --lat 32.38 --lon -106.48 --alt-m 1200 --time 1973-04-16T11:06:00Z)
spinaxis_cli_test(env_moon_wsmr 0 "\"azimuth_deg\": 252\\.9[78].*\"elevation_deg\": 6\\.8[89]"
                  env moon --lat 32.38 --lon -106.48 --alt-m 1200 --time 1973-04-16T11:06:00Z)
spinaxis_cli_test(env_report_a09 0 "A09\\.209-1.*376\\.00"
                  env report configs/a09_209_1.yaml --step-s 25)
spinaxis_cli_test(env_report_json 0 "\"rows\": \\["
                  env report configs/a09_209_1.yaml --step-s 50 --json)
# Bad input: exit 1 with a message naming the problem; usage errors: exit 2.
spinaxis_cli_test(env_field_bad_time 1 "1973-13-16"
                  env field --lat 32.38 --lon -106.48 --time 1973-13-16T11:06:00Z)
spinaxis_cli_test(env_field_missing_lat 2 "--lat"
                  env field --lon -106.48 --time 1973-04-16T11:06:00Z)
spinaxis_cli_test(env_field_lat_out_of_range 2 "--lat"
                  env field --lat 95 --lon -106.48 --time 1973-04-16T11:06:00Z)
spinaxis_cli_test(env_report_missing_file 1 "no_such_flight\\.yaml"
                  env report tests/data/no_such_flight.yaml)
spinaxis_cli_test(no_subcommand 2 "subcommand")
spinaxis_cli_test(help 0 "env.*check" --help)
spinaxis_cli_test(env_report_help 0 "--step-s" env report --help)

# check: a valid bundle summarised (exit 0), bad ones listed with file and line (exit 1).
spinaxis_cli_test(check_good 0 "status: valid.*56 samples.*5 readouts, 2 with angles"
                  check tests/data/bundles/good)
spinaxis_cli_test(check_good_json 0 "\"valid\": true" check tests/data/bundles/good --json)
spinaxis_cli_test(check_bad_values 1 "magnetometer\\.csv:3: column 2 \\(x_v\\).*magnetometer\\.csv:6: column 1 \\(t\\)"
                  check tests/data/bundles/bad_values)
spinaxis_cli_test(check_bad_config 1 "flight\\.yaml:[0-9]+:" check tests/data/bundles/bad_config)
spinaxis_cli_test(check_missing_files 1 "magnetometer\\.csv" check tests/data/bundles/missing_files)
spinaxis_cli_test(check_no_dir 1 "no_such_bundle" check tests/data/no_such_bundle)
spinaxis_cli_test(check_usage 2 "bundle" check)

# simulate: the clean cone preset into the build tree, then a config with an unknown key.
spinaxis_cli_test(simulate_clean_cone 0 "simulated A09\\.209-1 \\(seed 3\\)"
                  simulate configs/sim/clean_cone.yaml --out ${CMAKE_BINARY_DIR}/cli_simulate_clean_cone --seed 3)
set_tests_properties(tools/cli.simulate_clean_cone PROPERTIES FIXTURES_SETUP simulate_clean_cone)
add_test(NAME tools/cli.simulate_clean_cone_bundle_exists
         COMMAND ${CMAKE_COMMAND} -E cat ${CMAKE_BINARY_DIR}/cli_simulate_clean_cone/flight.yaml
                 ${CMAKE_BINARY_DIR}/cli_simulate_clean_cone/magnetometer.csv
                 ${CMAKE_BINARY_DIR}/cli_simulate_clean_cone/truth.csv
                 ${CMAKE_BINARY_DIR}/cli_simulate_clean_cone/simulation.yaml
                 ${CMAKE_BINARY_DIR}/cli_simulate_clean_cone/truth_parameters.json)
set_tests_properties(tools/cli.simulate_clean_cone_bundle_exists PROPERTIES FIXTURES_REQUIRED simulate_clean_cone
                     PASS_REGULAR_EXPRESSION "seed: 3")
spinaxis_cli_test(simulate_bad_key 1 "bad_simulation\\.yaml:[0-9]+: .*spn_s"
                  simulate tests/data/sim/bad_simulation.yaml --out ${CMAKE_BINARY_DIR}/cli_simulate_bad)
spinaxis_cli_test(simulate_missing_out 2 "--out" simulate configs/sim/clean_cone.yaml)
