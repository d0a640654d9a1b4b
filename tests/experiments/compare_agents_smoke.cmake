# compare_agents at a tiny scale: Dyna-Q on CartPole with two strategies writes every output;
# an agent/env mismatch is rejected with exit code 2 before anything is written.
file(REMOVE_RECURSE ${OUT})
execute_process(COMMAND ${MAIN} --agent dynaq --env CartPole-v1 --seeds 1 --episodes 3 --strategies none,adaptive
                        --out ${OUT} --log-level warn
  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "compare_agents exited ${rc}: ${err}")
endif()
foreach(f summary.md aggregate.csv returns.png horizons.png none/seed_0/episodes.csv adaptive/seed_0/episodes.csv)
  if(NOT EXISTS ${OUT}/${f})
    message(FATAL_ERROR "missing output ${f}")
  endif()
endforeach()
execute_process(COMMAND ${MAIN} --agent ddpg --env CartPole-v1 --out ${OUT}_bad RESULT_VARIABLE rc ERROR_VARIABLE err OUTPUT_VARIABLE out)
string(FIND "${out}${err}" "has discrete actions" pos)
if(NOT rc EQUAL 2 OR pos EQUAL -1 OR EXISTS ${OUT}_bad)
  message(FATAL_ERROR "mismatch not rejected cleanly (exit ${rc}): ${out}${err}")
endif()
