# `spinaxis gyro` (report section 1): real inputs (a simulated drifting MIDAS flight, with fusion
# and plots) and inputs that must fail. Uses spinaxis_cli_test of tests/tools/cli_tests.cmake.
spinaxis_cli_test(gyro_drift 0 "gyro platform midas.*roll  swaps/wraps 1[12][0-9].*Fourier.*vehicle study"
                  gyro configs/sim/gyro_flight_drift.yaml --out ${CMAKE_BINARY_DIR}/cli_gyro_drift --angle-noise-deg 0.05)
spinaxis_cli_test(gyro_drift_fused 0 "fusion \\(converged.*drift rate 0\\.0[12][0-9]* -0\\.01[0-9]* 0\\.0[12]"
                  gyro configs/sim/gyro_flight_drift.yaml --out ${CMAKE_BINARY_DIR}/cli_gyro_drift_fused
                  --fuse-magnetometer --no-fits)
spinaxis_cli_test(gyro_plots 0 "plots (written|skipped)"
                  gyro configs/sim/gyro_flight_drift.yaml --out ${CMAKE_BINARY_DIR}/cli_gyro_plots --no-fits --plots)
spinaxis_cli_test(gyro_no_gyro_section 1 "no `gyro:` section"
                  gyro configs/sim/clean_cone.yaml --out ${CMAKE_BINARY_DIR}/cli_gyro_bad)
spinaxis_cli_test(gyro_missing_input 1 "no_such_flight\\.yaml" gyro tests/data/no_such_flight.yaml --out ${CMAKE_BINARY_DIR}/cli_gyro_bad)
spinaxis_cli_test(gyro_bad_noise 2 "--angle-noise-deg" gyro configs/sim/gyro_flight_drift.yaml --angle-noise-deg -1)
