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

# simulate: the MIDAS gyro preset (gyro.csv), then `check` on the bundle it wrote.
spinaxis_cli_test(simulate_gyro_flight 0 "simulated GYRO-SIM-1 \\(seed 1\\)"
                  simulate configs/sim/gyro_flight.yaml --out ${CMAKE_BINARY_DIR}/cli_gyro)
set_tests_properties(tools/cli.simulate_gyro_flight PROPERTIES FIXTURES_SETUP simulate_gyro_flight)
spinaxis_cli_test(check_gyro_flight 0 "status: valid.*gyro"
                  check ${CMAKE_BINARY_DIR}/cli_gyro)
set_tests_properties(tools/cli.check_gyro_flight PROPERTIES FIXTURES_REQUIRED simulate_gyro_flight)
add_test(NAME tools/cli.simulate_gyro_flight_header
         COMMAND ${CMAKE_COMMAND} -E cat ${CMAKE_BINARY_DIR}/cli_gyro/flight.yaml ${CMAKE_BINARY_DIR}/cli_gyro/gyro.csv)
set_tests_properties(tools/cli.simulate_gyro_flight_header PROPERTIES FIXTURES_REQUIRED simulate_gyro_flight
                     PASS_REGULAR_EXPRESSION "platform: midas.*t,roll_count,pitch_count,yaw_count")

# reprocess + eval: a short window of the embedded A09.209-1 flight (simulated on the fly), then
# its evaluation against a simulated truth made with the same seed.
spinaxis_cli_test(reprocess_a09_window 0 "reprocessed A09\\.209-1.*converged"
                  reprocess configs/a09_209_1.yaml --out ${CMAKE_BINARY_DIR}/cli_reprocess_a09 --t-begin 130 --t-end 150)
set_tests_properties(tools/cli.reprocess_a09_window PROPERTIES FIXTURES_SETUP reprocess_a09)
spinaxis_cli_test(simulate_a09_truth 0 "simulated A09\\.209-1"
                  simulate configs/sim/a09_209_1.yaml --out ${CMAKE_BINARY_DIR}/cli_truth_a09 --seed 1)
set_tests_properties(tools/cli.simulate_a09_truth PROPERTIES FIXTURES_SETUP truth_a09)
spinaxis_cli_test(eval_a09_window 0 "window.*segment 3"
                  eval --truth ${CMAKE_BINARY_DIR}/cli_truth_a09 --solution ${CMAKE_BINARY_DIR}/cli_reprocess_a09)
set_tests_properties(tools/cli.eval_a09_window PROPERTIES FIXTURES_REQUIRED "reprocess_a09;truth_a09")
spinaxis_cli_test(reprocess_missing_input 1 "no_such_bundle" reprocess tests/data/no_such_bundle --out ${CMAKE_BINARY_DIR}/cli_none)
spinaxis_cli_test(reprocess_bad_method 1 "expected joint or legacy" reprocess configs/a09_209_1.yaml --method bogus --out ${CMAKE_BINARY_DIR}/cli_none)
spinaxis_cli_test(reprocess_bad_log_torque_walk 1 "dynamic_log_torque_sigma_per_sqrt_s"
                  reprocess configs/a09_209_1.yaml --process-log-torque 0 --t-begin 130 --t-end 150 --out ${CMAKE_BINARY_DIR}/cli_none)
spinaxis_cli_test(reprocess_bad_asymmetry_prior 1 "inertia_asymmetry_prior_sigma must be in"
                  reprocess configs/a09_209_1.yaml --asymmetry-prior 0 --t-begin 130 --t-end 150 --out ${CMAKE_BINARY_DIR}/cli_none)
spinaxis_cli_test(eval_missing 1 "attitude\\.csv|truth\\.csv|flight\\.yaml" eval --truth tests/data/no_such --solution tests/data/no_such)

# fit: the report's refinement fits (1.3.2-1.3.3) on a 200-row A18.006-4 pitch fixture
# (Eq. 1.3-2 with the report's coefficients, w = 2 pi / 13.7273, Gaussian noise 0.05 deg, 1 s step).
spinaxis_cli_test(fit_fourier_json 0 "\"omega\": 0\\.45[0-9]+.*\"rms\": 0\\.0[45][0-9]*.*\"stderr\""
                  fit fourier --csv tests/data/fit/pitch.csv --t t --y pitch --json)
spinaxis_cli_test(fit_fourier_text 0 "omega = 0\\.45[0-9]+ \\+- .*Fourier fit preferred"
                  fit fourier --csv tests/data/fit/pitch.csv --t t --y pitch --omega 0.46 --from 80 --to 279)
spinaxis_cli_test(fit_linear 0 "B = -0\\.00[0-9]+ \\+- .*rho \\(1\\.3\\.3\\.2\\) = -0\\.[0-9]+"
                  fit linear --csv tests/data/fit/pitch.csv --t t --y pitch --omega 0.4577)
spinaxis_cli_test(fit_poly_json 0 "\"min_rms_degree\": 6.*\"bic_degree\": 1"
                  fit poly --csv tests/data/fit/pitch.csv --t t --y pitch --max-degree 6 --json)
add_test(NAME tools/cli.fit_poly_out
         COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:spinaxis>
                 "-DARGS=fit|poly|--csv|tests/data/fit/pitch.csv|--t|t|--y|pitch|--max-degree|4|--out|${CMAKE_BINARY_DIR}/cli_fit_poly.csv"
                 -DEXPECT_RC=0 "-DEXPECT_REGEX=written to" -DWORKDIR=${SPINAXIS_SOURCE_DIR}
                 -DEXPECT_FILE=${CMAKE_BINARY_DIR}/cli_fit_poly.csv
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/tools/run_cli.cmake)
spinaxis_cli_test(fit_missing_column 1 "missing required column 'nope'"
                  fit fourier --csv tests/data/fit/pitch.csv --t t --y nope)
spinaxis_cli_test(fit_missing_file 1 "no_such\\.csv" fit linear --csv tests/data/fit/no_such.csv --t t --y pitch)
spinaxis_cli_test(fit_empty_window 1 "no rows" fit poly --csv tests/data/fit/pitch.csv --t t --y pitch --from 500)
spinaxis_cli_test(fit_bad_kind 2 "cubic" fit cubic --csv tests/data/fit/pitch.csv --t t --y pitch)
spinaxis_cli_test(fit_bad_degree 2 "--max-degree" fit poly --csv tests/data/fit/pitch.csv --t t --y pitch --max-degree 21)
