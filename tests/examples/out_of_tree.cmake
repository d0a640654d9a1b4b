# examples/out_of_tree against the installed package: install the build into a fresh prefix,
# configure and build the example project with find_package(adaptive_rollout CONFIG REQUIRED),
# then run its own agent with its own rule through compare_agents (the README's commands).
#   cmake -DBUILD=<build dir> -DSOURCE=<repo> -DWORK=<scratch dir> -P out_of_tree.cmake
file(REMOVE_RECURSE ${WORK})
function(run what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${what} exited ${rc}:\n${out}\n${err}")
  endif()
  set(last_output "${out}${err}" PARENT_SCOPE)
endfunction()
run("install" ${CMAKE_COMMAND} --install ${BUILD} --prefix ${WORK}/prefix)
foreach(f lib/cmake/adaptive_rollout/adaptive_rolloutConfig.cmake lib/cmake/adaptive_rollout/adaptive_rolloutConfigVersion.cmake
          include/adaptive_rollout/agents/adaptive_rollout.h lib/libar_agents.a bin/compare_agents
          share/adaptive_rollout/plot_returns.gp)
  if(NOT EXISTS ${WORK}/prefix/${f})
    message(FATAL_ERROR "the install lacks ${f}")
  endif()
endforeach()
run("configure" ${CMAKE_COMMAND} -S ${SOURCE}/examples/out_of_tree -B ${WORK}/build -DCMAKE_PREFIX_PATH=${WORK}/prefix
    -DCMAKE_BUILD_TYPE=Release)
run("build" ${CMAKE_COMMAND} --build ${WORK}/build -j 2)
run("--list-rules" ${WORK}/build/expected_sarsa --list-rules)
string(FIND "${last_output}" "value-threshold" pos)
if(pos EQUAL -1)
  message(FATAL_ERROR "--list-rules does not list value-threshold:\n${last_output}")
endif()
run("the example" ${WORK}/build/expected_sarsa --agent expected-sarsa --env CartPole-v1 --seeds 1 --episodes 2
    --strategies none,value-threshold:t=2 --out ${WORK}/out --no-plots --log-level warn)
if(NOT EXISTS "${WORK}/out/value-threshold:t=2/seed_0/episodes.csv")
  message(FATAL_ERROR "no run folder for value-threshold:t=2 in ${WORK}/out")
endif()
# The installed main finds its gnuplot script in the prefix, not in the source tree.
run("installed compare_agents --help" ${WORK}/prefix/bin/compare_agents --help)
string(FIND "${last_output}" "${WORK}/prefix/share/adaptive_rollout/plot_returns.gp" pos)
if(pos EQUAL -1)
  message(FATAL_ERROR "the installed compare_agents' default --plot-script is not in the prefix:\n${last_output}")
endif()
