# spinaxis sweep: the quick study end to end (real simulate + joint solve on a 10 s window, legacy
# recorded as failed while it is a stub), resume, the Slurm job-array script run locally (dry run
# and real shards + merge, checked row for row against the unsharded run by `sweep merge` itself,
# which fails when a key's results differ), the plot script, and inputs that must fail.
set(SWEEP_CLI_DIR ${CMAKE_BINARY_DIR}/cli_sweep)

add_test(NAME tools/cli.sweep_clean COMMAND ${CMAKE_COMMAND} -E rm -rf ${SWEEP_CLI_DIR})
set_tests_properties(tools/cli.sweep_clean PROPERTIES FIXTURES_SETUP sweep_clean)

spinaxis_cli_test(sweep_quick 0
                  "2 cells x 1 trials x 2 methods.*ran 2 trials \\(4 records, [0-9] failed\\).*trials/s.*photometers\\.angle_sigma_deg.*joint .*legacy"
                  sweep configs/studies/quick.yaml --out ${SWEEP_CLI_DIR}/quick --jobs 2)
set_tests_properties(tools/cli.sweep_quick PROPERTIES FIXTURES_REQUIRED sweep_clean FIXTURES_SETUP sweep_quick)

# Started again: nothing lost, nothing run twice.
spinaxis_cli_test(sweep_quick_resume 0 "ran 0 trials \\(0 records, 0 failed\\).*4 records were done before.*4 records"
                  sweep configs/studies/quick.yaml --out ${SWEEP_CLI_DIR}/quick --jobs 2)
set_tests_properties(tools/cli.sweep_quick_resume PROPERTIES FIXTURES_REQUIRED sweep_quick)

# The job-array script builds the right command line from SLURM_ARRAY_TASK_ID / _COUNT.
add_test(NAME tools/cli.sweep_slurm_dry_run
         COMMAND ${CMAKE_COMMAND} -E env SLURM_ARRAY_TASK_ID=3 SLURM_ARRAY_TASK_COUNT=8 SLURM_CPUS_PER_TASK=4
                 SPINAXIS_SWEEP_DRY_RUN=1 "SPINAXIS_SWEEP_ARGS=--trials 5"
                 bash ${SPINAXIS_SOURCE_DIR}/tools/sweep_slurm.sbatch configs/studies/quick.yaml /scratch/out)
set_tests_properties(tools/cli.sweep_slurm_dry_run PROPERTIES PASS_REGULAR_EXPRESSION
    "^spinaxis sweep configs/studies/quick\\.yaml --shard 3/8 --out /scratch/out/shard_3 --jobs 4 --progress-interval 60 --trials 5 *\n$")
add_test(NAME tools/cli.sweep_slurm_dry_run_merge
         COMMAND ${CMAKE_COMMAND} -E env SPINAXIS_SWEEP_DRY_RUN=1 SPINAXIS_SWEEP_MERGE=1
                 bash ${SPINAXIS_SOURCE_DIR}/tools/sweep_slurm.sbatch configs/studies/quick.yaml ${SWEEP_CLI_DIR}/slurm)
set_tests_properties(tools/cli.sweep_slurm_dry_run_merge PROPERTIES FIXTURES_REQUIRED sweep_slurm_shards
    PASS_REGULAR_EXPRESSION "sweep merge .*/slurm/shard_1 .*/slurm/shard_2 --out .*/slurm/merged")

# The same script for real, as two array tasks, then its merge step.
foreach(k 1 2)
  add_test(NAME tools/cli.sweep_slurm_shard_${k}
           COMMAND ${CMAKE_COMMAND} -E env SLURM_ARRAY_TASK_ID=${k} SLURM_ARRAY_TASK_COUNT=2 SLURM_CPUS_PER_TASK=1
                   SPINAXIS=$<TARGET_FILE:spinaxis>
                   bash ${SPINAXIS_SOURCE_DIR}/tools/sweep_slurm.sbatch configs/studies/quick.yaml ${SWEEP_CLI_DIR}/slurm
           WORKING_DIRECTORY ${SPINAXIS_SOURCE_DIR})
  set_tests_properties(tools/cli.sweep_slurm_shard_${k} PROPERTIES FIXTURES_REQUIRED sweep_clean
                       FIXTURES_SETUP sweep_slurm_shards PASS_REGULAR_EXPRESSION "shard ${k}/2.*ran 1 trials")
endforeach()
add_test(NAME tools/cli.sweep_slurm_merge
         COMMAND ${CMAKE_COMMAND} -E env SPINAXIS_SWEEP_MERGE=1 SPINAXIS=$<TARGET_FILE:spinaxis>
                 bash ${SPINAXIS_SOURCE_DIR}/tools/sweep_slurm.sbatch configs/studies/quick.yaml ${SWEEP_CLI_DIR}/slurm
         WORKING_DIRECTORY ${SPINAXIS_SOURCE_DIR})
set_tests_properties(tools/cli.sweep_slurm_merge PROPERTIES FIXTURES_REQUIRED sweep_slurm_shards
                     FIXTURES_SETUP sweep_slurm_merged PASS_REGULAR_EXPRESSION "merged 2 folders .*: 4 records")
# Shards merged == the unsharded run, row for row (timing excluded): merge refuses any difference.
spinaxis_cli_test(sweep_shards_equal_unsharded 0 "merged 2 folders .*: 4 records"
                  sweep merge ${SWEEP_CLI_DIR}/quick ${SWEEP_CLI_DIR}/slurm/merged --out ${SWEEP_CLI_DIR}/check)
set_tests_properties(tools/cli.sweep_shards_equal_unsharded PROPERTIES FIXTURES_REQUIRED "sweep_quick;sweep_slurm_merged")

# Plots (skips with a message, exit 0, when matplotlib is missing).
add_test(NAME tools/cli.sweep_plot
         COMMAND /usr/bin/python3 ${SPINAXIS_SOURCE_DIR}/tools/plot_sweep.py ${SWEEP_CLI_DIR}/quick)
set_tests_properties(tools/cli.sweep_plot PROPERTIES FIXTURES_REQUIRED sweep_quick
                     PASS_REGULAR_EXPRESSION "wrote .*sweep\\.png|matplotlib is not available")

# Inputs that must fail: an experiment given as a study (unknown key, located), a bad shard, a
# missing study, merge of a folder that is not a sweep, usage errors.
spinaxis_cli_test(sweep_not_a_study 1 "a09_209_1\\.yaml:[0-9]+: .*unknown key"
                  sweep configs/sim/a09_209_1.yaml --out ${SWEEP_CLI_DIR}/none)
spinaxis_cli_test(sweep_bad_shard 1 "--shard '3/2'"
                  sweep configs/studies/quick.yaml --shard 3/2 --out ${SWEEP_CLI_DIR}/none)
spinaxis_cli_test(sweep_missing_study 1 "no_such_study\\.yaml" sweep tests/data/no_such_study.yaml)
spinaxis_cli_test(sweep_merge_not_a_sweep 1 "no trials\\.csv"
                  sweep merge tests/data --out ${SWEEP_CLI_DIR}/none)
spinaxis_cli_test(sweep_merge_missing_out 2 "--out" sweep merge tests/data)
spinaxis_cli_test(sweep_bad_trials 2 "--trials" sweep configs/studies/quick.yaml --trials 0)
