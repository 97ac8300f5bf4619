# Command-line tests of `spinaxis reprocess --method legacy` (the report's method, issue 4).
# The embedded A09.209-1 flight (simulated on the fly, seed 1) over the whole 51-376 s window.
spinaxis_cli_test(reprocess_a09_legacy 0
                  "reprocessed A09\\.209-1.*report's method.*legacy solution over 51\\.0-376\\.0 s: TxL pair.*TxL search \\(section 3\\.5\\)"
                  reprocess configs/a09_209_1.yaml --method legacy --out ${CMAKE_BINARY_DIR}/cli_legacy)
# A window too short for the cone: exit 1 with a message naming the problem.
spinaxis_cli_test(reprocess_a09_legacy_short_window 1 "less than 20 s"
                  reprocess configs/a09_209_1.yaml --method legacy --t-begin 100 --t-end 110 --out ${CMAKE_BINARY_DIR}/cli_legacy_short)
