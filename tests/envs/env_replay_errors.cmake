# env_replay must reject bad input with exit code 2 and a message naming the value and what was
# expected, before printing any trajectory line. Run by ctest: cmake -DENV_REPLAY=... -P this.
function(expect_rejected expected_fragment)
  execute_process(COMMAND ${ENV_REPLAY} ${ARGN}
    RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 2)
    message(FATAL_ERROR "env_replay ${ARGN}: exit code ${rc}, expected 2 (stderr: ${err})")
  endif()
  string(FIND "${err}" "${expected_fragment}" pos)
  if(pos EQUAL -1)
    message(FATAL_ERROR "env_replay ${ARGN}: stderr '${err}' lacks '${expected_fragment}'")
  endif()
  if(NOT out STREQUAL "")
    message(FATAL_ERROR "env_replay ${ARGN}: printed '${out}' before failing")
  endif()
endfunction()

expect_rejected("--state has 3 values; CartPole-v1 expects 4" --env cartpole --state 0.1,0.2,0.3 --actions 1)
expect_rejected("--state has 5 values" --env cartpole --state 0,0,0,0,0 --actions 1)
expect_rejected("unknown action '2' at position 3" --env cartpole --state 0,0,0,0 --actions 1,0,2)
expect_rejected("unknown action 'x' at position 1" --env cartpole --state 0,0,0,0 --actions x)
expect_rejected("--state value 2 'abc' is not a finite number" --env cartpole --state 0,abc,0,0 --actions 1)
expect_rejected("unknown env 'pong'" --env pong --state 0,0,0,0 --actions 1)
expect_rejected("--actions is required" --env cartpole --state 0,0,0,0)

# The documented example works and prints the header plus one line per action.
execute_process(COMMAND ${ENV_REPLAY} --env cartpole --state 0.01,-0.02,0.03,0.04 --actions 1,0,1,1,0
  RESULT_VARIABLE rc OUTPUT_VARIABLE out)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "README example exited ${rc}")
endif()
string(REGEX MATCHALL "\n" lines "${out}")
list(LENGTH lines n)
if(NOT n EQUAL 6)
  message(FATAL_ERROR "README example printed ${n} lines, expected 6:\n${out}")
endif()

# The other envs: state length per env, torques for pendulum.
expect_rejected("--state has 3 values; Acrobot-v1 expects 4" --env acrobot --state 0,0,0 --actions 1)
expect_rejected("unknown action '3' at position 1; MountainCar-v0 expects an integer in [0, 2]" --env mountaincar --state -0.5,0 --actions 3)
expect_rejected("action 2 'abc' is not a finite number" --env pendulum --state 0,0 --actions 0.5,abc)
execute_process(COMMAND ${ENV_REPLAY} --env pendulum --state 3.0,0.5 --actions 1.5,-2,0.25
  RESULT_VARIABLE rc OUTPUT_VARIABLE out)
if(NOT rc EQUAL 0 OR NOT out MATCHES "^step,theta,theta_dot,reward,terminated,truncated\n1,")
  message(FATAL_ERROR "pendulum example failed (${rc}):\n${out}")
endif()
