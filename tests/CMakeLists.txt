include(GoogleTest)
# Debian's interpreter (installed by scripts/deps.sh) rather than whatever python3 comes first.
if(EXISTS /usr/bin/python3 AND NOT Python3_EXECUTABLE)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter)

# One executable per source folder; each file mirrors a source file.
ar_add_test(envs_tests
  SOURCES envs/cartpole_test.cpp envs/classic_test.cpp envs/replay_input_test.cpp envs/termination_test.cpp
  LIBS ar::envs)
ar_add_test(models_tests
  SOURCES models/mlp_test.cpp models/models_test.cpp models/training_test.cpp models/state_test.cpp models/kernels/fast_tanh_test.cpp models/kernels/mc_head_test.cpp models/kernels/small_mlp_test.cpp models/kernels/dense_test.cpp models/kernels/isa_test.cpp models/kernels/blas_test.cpp
  LIBS ar::models ar::framework)
# The whole models suite again with the kernels capped at their generic and AVX2 builds
# (AR_KERNEL_ISA, models/kernels/isa.h): the paths a CPU without AVX-512 or AVX2 takes.
foreach(isa generic avx2)
  add_test(NAME models_tests.kernel_isa_${isa} COMMAND models_tests)
  set_tests_properties(models_tests.kernel_isa_${isa} PROPERTIES ENVIRONMENT "AR_KERNEL_ISA=${isa};OPENBLAS_NUM_THREADS=1")
endforeach()
ar_add_test(framework_tests
  SOURCES framework/experiment_test.cpp framework/horizon_rules_test.cpp framework/io_test.cpp
          framework/labels_test.cpp framework/loop_test.cpp framework/particles_test.cpp framework/replay_test.cpp
          framework/rollout_test.cpp framework/seeding_test.cpp framework/calibration_test.cpp framework/runtime_test.cpp
  LIBS ar::framework)
ar_add_test(agents_tests
  SOURCES agents/agent_util_test.cpp agents/checkpoint_test.cpp agents/ddpg_test.cpp agents/dynaq_test.cpp agents/vlearning_test.cpp
  LIBS ar::agents)
# Learning checks with small fixed budgets: ctest -L slow runs only these, -LE slow skips them.
if(AR_SLOW_TESTS)
  ar_add_test(agents_slow_tests
    SOURCES agents/agents_learning_test.cpp agents/vlearning_learning_test.cpp
    LIBS ar::agents
    LABELS slow)
endif()

# Deterministic random-input drivers (tests/fuzz/fuzz_main.h) for the label grammar,
# env_replay's parser and the mains' config-file reader, a fixed budget each; under -DAR_SANITIZE they run with ASan and UBSan.
foreach(target fuzz_labels fuzz_env_replay fuzz_config)
  add_executable(${target} fuzz/${target}.cpp)
  target_link_libraries(${target} PRIVATE ar::agents ar::framework CLI11::CLI11)
  ar_set_warnings(${target})
  ar_use_torch_pch(${target})
endforeach()
add_test(NAME fuzz.labels COMMAND fuzz_labels ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus/labels.txt 20000 1)
add_test(NAME fuzz.env_replay COMMAND fuzz_env_replay ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus/env_replay.txt 20000 1)
add_test(NAME fuzz.config COMMAND fuzz_config ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus/config.txt 5000 1)
set_tests_properties(fuzz.labels fuzz.env_replay fuzz.config PROPERTIES LABELS "unit;fuzz" PASS_REGULAR_EXPRESSION "no failure")

# env_replay against independent transcriptions of Gymnasium's envs (tests/envs/gym_reference.py).
if(AR_BUILD_EXPERIMENTS AND Python3_Interpreter_FOUND)
  foreach(env cartpole cartpole-v0 acrobot mountaincar pendulum)
    add_test(NAME env_replay.matches_reference.${env}
      COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/envs/gym_reference.py
              --env-replay $<TARGET_FILE:env_replay> --env ${env} --cases 300 --seed 1)
  endforeach()
  add_test(NAME env_replay.rejects_bad_input
    COMMAND ${CMAKE_COMMAND} -DENV_REPLAY=$<TARGET_FILE:env_replay>
            -P ${CMAKE_CURRENT_SOURCE_DIR}/envs/env_replay_errors.cmake)
endif()

# The paper's experiment main end to end at a tiny scale: CSVs, summary and the three PNGs.
if(AR_BUILD_EXPERIMENTS)
  add_test(NAME paper_cartpole.smoke
    COMMAND ${CMAKE_COMMAND} -DMAIN=$<TARGET_FILE:paper_cartpole> -DOUT=${CMAKE_CURRENT_BINARY_DIR}/paper_cartpole_smoke
            -P ${CMAKE_CURRENT_SOURCE_DIR}/experiments/paper_cartpole_smoke.cmake)
  set_tests_properties(paper_cartpole.smoke PROPERTIES ENVIRONMENT "OPENBLAS_NUM_THREADS=1" LABELS slow)
  add_test(NAME compare_agents.smoke
    COMMAND ${CMAKE_COMMAND} -DMAIN=$<TARGET_FILE:compare_agents> -DOUT=${CMAKE_CURRENT_BINARY_DIR}/compare_agents_smoke
            -P ${CMAKE_CURRENT_SOURCE_DIR}/experiments/compare_agents_smoke.cmake)
  set_tests_properties(compare_agents.smoke PROPERTIES ENVIRONMENT "OPENBLAS_NUM_THREADS=1" LABELS slow)
  add_test(NAME calibrate_rollout.smoke
    COMMAND ${CMAKE_COMMAND} -DMAIN=$<TARGET_FILE:calibrate_rollout> -DOUT=${CMAKE_CURRENT_BINARY_DIR}/calibrate_rollout_smoke
            -P ${CMAKE_CURRENT_SOURCE_DIR}/experiments/calibrate_rollout_smoke.cmake)
  set_tests_properties(calibrate_rollout.smoke PROPERTIES ENVIRONMENT "OPENBLAS_NUM_THREADS=1" LABELS slow)
endif()

if(Python3_Interpreter_FOUND)
  add_test(NAME experiments.compare_runs
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/experiments/compare_runs_test.py
            ${PROJECT_SOURCE_DIR}/experiments/compare_runs.py)
  add_test(NAME experiments.ceiling_power
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/experiments/ceiling_power_test.py
            ${PROJECT_SOURCE_DIR}/experiments/ceiling_power.py)
  add_test(NAME experiments.matched_horizon
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/experiments/matched_horizon_test.py
            ${PROJECT_SOURCE_DIR}/experiments/matched_horizon.py)
  add_test(NAME experiments.run_costs
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/experiments/run_costs_test.py
            ${PROJECT_SOURCE_DIR}/experiments/run_costs.py)
  add_test(NAME experiments.paired_seeds
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/experiments/paired_seeds_test.py
            ${PROJECT_SOURCE_DIR}/experiments/paired_seeds.py)
endif()

# The reliability table (hostile inputs, divergence, concurrent invocations, resume hygiene)
# against the built mains; diverging_agent is a compare_agents with an agent that diverges.
if(AR_BUILD_EXPERIMENTS AND Python3_Interpreter_FOUND)
  ar_add_main(diverging_agent experiments/diverging_agent.cpp)
  target_link_libraries(diverging_agent PRIVATE ar_compare_agents)
  add_test(NAME experiments.hostile_inputs
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/experiments/hostile_inputs.py
            --bin-dir $<TARGET_FILE_DIR:paper_cartpole> --examples-dir $<TARGET_FILE_DIR:tutorial_agent>
            --diverging $<TARGET_FILE:diverging_agent>)
  set_tests_properties(experiments.hostile_inputs PROPERTIES ENVIRONMENT "OPENBLAS_NUM_THREADS=1" LABELS slow)
  # Shards of one sweep at once into one folder (one killed, one chosen by Slurm's variables) and
  # the job-array script under a stand-in sbatch equal one process (docs/cluster.md).
  add_test(NAME experiments.shards
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/experiments/shards.py
            --main $<TARGET_FILE:paper_cartpole> --compare-runs ${PROJECT_SOURCE_DIR}/experiments/compare_runs.py
            --sbatch-script ${PROJECT_SOURCE_DIR}/scripts/slurm/paper_full.sbatch)
  set_tests_properties(experiments.shards PROPERTIES ENVIRONMENT "OPENBLAS_NUM_THREADS=1" LABELS slow)
  # Sweeps SIGKILLed at random moments and restarted equal uninterrupted ones (checkpoints).
  add_test(NAME experiments.checkpoints
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/experiments/checkpoints.py
            --paper-cartpole $<TARGET_FILE:paper_cartpole> --compare-agents $<TARGET_FILE:compare_agents>
            --compare-runs ${PROJECT_SOURCE_DIR}/experiments/compare_runs.py)
  set_tests_properties(experiments.checkpoints PROPERTIES ENVIRONMENT "OPENBLAS_NUM_THREADS=1" LABELS slow)
endif()

# scripts/study_snapshot.sh, which carries a study's complete runs across sessions.
add_test(NAME scripts.study_snapshot
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/study_snapshot_test.sh ${PROJECT_SOURCE_DIR}/scripts/study_snapshot.sh)

# scripts/study_lib.sh: pin_binary with a given commit (a study computed by another's code),
# need_runs, matched_value, cv1_study_setup with study_run, link_report (through cv1_report) and keep_copies.
add_test(NAME scripts.study_lib
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/study_lib_test.sh ${PROJECT_SOURCE_DIR}/scripts/study_lib.sh)

add_test(NAME scripts.study_queue_status COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/study_queue.sh status)
set_tests_properties(scripts.study_queue_status PROPERTIES
  PASS_REGULAR_EXPRESSION "study_mechanism_v1: [0-9]+ complete runs.*study_rules: .*study_sim_scale_v1: .*study_figure2: .*study_cartpole_v1: [0-9]+ complete runs")
add_test(NAME scripts.study_queue_rejects_bad_command COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/study_queue.sh sav)
set_tests_properties(scripts.study_queue_rejects_bad_command PROPERTIES
  PASS_REGULAR_EXPRESSION "command 'sav' is invalid; expected restore, run, save or status")

# The tutorial agent (docs/writing-an-agent.md) runs with the shared rollout.
if(AR_BUILD_EXPERIMENTS)
  add_test(NAME examples.tutorial_agent COMMAND $<TARGET_FILE:tutorial_agent> --strategy fixed2 --episodes 3)
  set_tests_properties(examples.tutorial_agent PROPERTIES PASS_REGULAR_EXPRESSION "episode 2 return")
  # A rule defined only in examples/custom_rule.cpp, run by compare_agents through the registry.
  add_test(NAME examples.custom_rule
    COMMAND ${CMAKE_COMMAND} -DMAIN=$<TARGET_FILE:custom_rule> -DOUT=${CMAKE_CURRENT_BINARY_DIR}/custom_rule_out
            -P ${CMAKE_CURRENT_SOURCE_DIR}/examples/custom_rule.cmake)
  set_tests_properties(examples.custom_rule PROPERTIES ENVIRONMENT "OPENBLAS_NUM_THREADS=1")
  # examples/out_of_tree: install to a prefix, build the example project against it, run it.
  add_test(NAME examples.out_of_tree
    COMMAND ${CMAKE_COMMAND} -DBUILD=${PROJECT_BINARY_DIR} -DSOURCE=${PROJECT_SOURCE_DIR}
            -DWORK=${CMAKE_CURRENT_BINARY_DIR}/out_of_tree -P ${CMAKE_CURRENT_SOURCE_DIR}/examples/out_of_tree.cmake)
  set_tests_properties(examples.out_of_tree PROPERTIES ENVIRONMENT "OPENBLAS_NUM_THREADS=1" LABELS "slow" TIMEOUT 900)
  add_test(NAME examples.add_subdirectory
    COMMAND ${CMAKE_COMMAND} -DSOURCE=${PROJECT_SOURCE_DIR} -DWORK=${CMAKE_CURRENT_BINARY_DIR}/add_subdirectory
            -P ${CMAKE_CURRENT_SOURCE_DIR}/examples/add_subdirectory.cmake)
endif()

# Benchmarks in smoke mode: they run and print what they promise; no timing is asserted.
if(AR_BUILD_EXPERIMENTS)
  add_test(NAME bench_vlearning.smoke COMMAND $<TARGET_FILE:bench_vlearning> --strategy fixed --horizon 2 --steps 60)
  set_tests_properties(bench_vlearning.smoke PROPERTIES
    PASS_REGULAR_EXPRESSION "\"strategy\": \"fixed2\".*\"steps\": 60,.*\"steps_per_s\": [0-9].*\"mflop_per_step\": [0-9].*\"peak_rss_mb\": [0-9]")
  # AR_KERNEL_ISA caps the kernels' instruction set (models/kernels/isa.h); a bad value is refused.
  add_test(NAME bench_vlearning.kernel_isa_cap COMMAND $<TARGET_FILE:bench_vlearning> --strategy fixed --horizon 2 --steps 40)
  set_tests_properties(bench_vlearning.kernel_isa_cap PROPERTIES ENVIRONMENT "AR_KERNEL_ISA=generic"
    PASS_REGULAR_EXPRESSION "\"steps\": 40,.*\"kernel_isa\": \"generic\", \"torch_cpu\": \"NO AVX\", \"blas_core\": \"[A-Za-z0-9]+\"")
  add_test(NAME bench_vlearning.rejects_bad_kernel_isa COMMAND $<TARGET_FILE:bench_vlearning> --strategy fixed --horizon 2 --steps 5)
  set_tests_properties(bench_vlearning.rejects_bad_kernel_isa PROPERTIES ENVIRONMENT "AR_KERNEL_ISA=sse9"
    PASS_REGULAR_EXPRESSION "AR_KERNEL_ISA='sse9' is invalid; expected auto, avx512, avx2 or generic")
  add_test(NAME bench_vlearning.rejects_bad_strategy COMMAND $<TARGET_FILE:bench_vlearning> --strategy fixed7x --steps 5)
  set_tests_properties(bench_vlearning.rejects_bad_strategy PROPERTIES WILL_FAIL TRUE)
  add_test(NAME bench_agents.smoke COMMAND $<TARGET_FILE:bench_agents> --agent ddpg:random_steps=20:learning_starts=20:batch=16
           --env Pendulum-v1 --strategy fixed2 --steps 60)
  set_tests_properties(bench_agents.smoke PROPERTIES
    PASS_REGULAR_EXPRESSION "\"agent\": \"ddpg.*\"strategy\": \"fixed2\".*\"steps\": 60,.*\"steps_per_s\": [0-9].*\"share_rollout\": 0[.][0-9].*\"share_other\": 0[.][0-9]")
  add_test(NAME bench_agents.op_counts COMMAND $<TARGET_FILE:bench_agents> --agent dynaq --env CartPole-v1
           --strategy fixed2 --steps 60 --op-counts 3)
  set_tests_properties(bench_agents.op_counts PROPERTIES
    PASS_REGULAR_EXPRESSION "torch ops per env step: [0-9.]+ in all\n +[0-9.]+  aten::[a-z_]+\n +[0-9.]+  aten::[a-z_]+\n +[0-9.]+  aten::")
  add_test(NAME bench_agents.rejects_bad_strategy COMMAND $<TARGET_FILE:bench_agents> --strategy fixed7x --steps 5)
  set_tests_properties(bench_agents.rejects_bad_strategy PROPERTIES WILL_FAIL TRUE)
  add_test(NAME bench_cost_curves.smoke COMMAND $<TARGET_FILE:bench_cost_curves> --particles 5 --widths 64 --batches 32
           --horizons 1,2 --ensembles 1,2 --repeats 1 --min-time 0 --warm-steps 40 --out ${CMAKE_CURRENT_BINARY_DIR}/cost_curves_smoke.csv)
  set_tests_properties(bench_cost_curves.smoke PROPERTIES
    PASS_REGULAR_EXPRESSION "GEMM ceiling[^\n]*: [0-9.]+ GFLOP/s.*[|] horizon [|] 1,2 [|] -?[0-9.]+ [|].*[|] ensemble [|] 1,2 [|] -?[0-9.]+ [|].*written: ")
  add_test(NAME bench_cost_curves.other_rule COMMAND $<TARGET_FILE:bench_cost_curves> --rule random-stop:mean=1.5 --particles 5
           --widths 64 --batches 32 --horizons 5 --ensembles 1 --repeats 1 --min-time 0 --warm-steps 40
           --out ${CMAKE_CURRENT_BINARY_DIR}/cost_curves_rule.csv)
  set_tests_properties(bench_cost_curves.other_rule PROPERTIES PASS_REGULAR_EXPRESSION "[|] horizon [|] 5 [|].*written: ")
  add_test(NAME bench_cost_curves.rejects_unknown_rule COMMAND $<TARGET_FILE:bench_cost_curves> --rule bogus --out cost_curves_bad.csv)
  set_tests_properties(bench_cost_curves.rejects_unknown_rule PROPERTIES WILL_FAIL TRUE)
  add_test(NAME bench_cost_curves.rejects_bad_horizon COMMAND $<TARGET_FILE:bench_cost_curves> --horizons 0 --out cost_curves_bad.csv)
  set_tests_properties(bench_cost_curves.rejects_bad_horizon PROPERTIES WILL_FAIL TRUE)
  add_test(NAME bench_micro.smoke COMMAND $<TARGET_FILE:bench_micro> --benchmark_min_time=0)
  set_tests_properties(bench_micro.smoke PROPERTIES PASS_REGULAR_EXPRESSION "BM_LearnStep/adaptive_unnorm")
  if(Python3_Interpreter_FOUND)
    # The side-by-side script without the peer (python3-torch is not a dependency of the tests).
    add_test(NAME perf_compare.smoke
      COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/experiments/perf_compare.py
              --bench $<TARGET_FILE:bench_vlearning> --smoke)
    set_tests_properties(perf_compare.smoke PROPERTIES PASS_REGULAR_EXPRESSION "\\| fixed5 \\|.*Two fixed5 runs at once")
    # The rules/sources cost table runs for a non-default rule and source (no timing asserted).
    add_test(NAME rule_costs.smoke
      COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/experiments/rule_costs.py
              --bench $<TARGET_FILE:bench_vlearning> --labels fixed2,random-stop:mean=2 --uncertainty ensemble:e=2
              --steps 40 --repeats 1)
    set_tests_properties(rule_costs.smoke PROPERTIES PASS_REGULAR_EXPRESSION "\\| random-stop:mean=2 \\| ensemble:e=2 \\|")
    # Two builds side by side (here the same one twice), any agent (no timing asserted).
    add_test(NAME agent_speed.smoke
      COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/experiments/agent_speed.py
              --bin $<TARGET_FILE:compare_agents> --bin $<TARGET_FILE:compare_agents> --agent dynaq --env CartPole-v1
              --strategy fixed2 --episodes 3 --repeats 1)
    set_tests_properties(agent_speed.smoke PROPERTIES PASS_REGULAR_EXPRESSION "\\| [0-9.]+ \\| [0-9.]+-[0-9.]+ \\| [0-9]+ \\| 1[.]00x \\|")
  endif()
endif()

# The statistics of the strategy-difference script (Student t quantiles, Welch's interval) on known cases.
if(Python3_Interpreter_FOUND)
  add_test(NAME strategy_differences.self_test
    COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/experiments/strategy_differences.py --self-test)
  set_tests_properties(strategy_differences.self_test PROPERTIES PASS_REGULAR_EXPRESSION "self-test: ok")
  # The competence table of the no-rollout baselines (issue 15 part 5) on a synthetic folder.
  add_test(NAME competence_table.self_test
    COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/experiments/competence_table.py --self-test)
  set_tests_properties(competence_table.self_test PROPERTIES PASS_REGULAR_EXPRESSION "self-test: ok")
  # The charging of stripped-library samples to our callers (docs/performance.md) on a known case.
  add_test(NAME perf_callers.self_test
    COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/experiments/perf_callers.py --self-test)
  set_tests_properties(perf_callers.self_test PROPERTIES PASS_REGULAR_EXPRESSION "self-test: ok")
endif()
