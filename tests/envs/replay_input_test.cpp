// env_replay's inputs: the state and action parsers and the finiteness check of the replay.
#include "envs/classic.h"
#include "envs/cartpole.h"
#include "envs/registry.h"
#include "envs/replay_input.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <string>

namespace ar {
namespace {

void expect_error(const std::function<void()>& f, const std::string& part) {
  try {
    f();
    FAIL() << "no error; expected one mentioning '" << part << "'";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
  }
}

TEST(ReplayInput, ParsesStatesAndActionsAndNamesWhatIsWrong) {
  CartPole env;
  const Eigen::VectorXd s = parse_replay_state(env, "0.01,-0.02,0.03,0.04");
  EXPECT_DOUBLE_EQ(s[3], 0.04);
  EXPECT_EQ(parse_replay_actions(env, "1,0,1").size(), 3u);
  expect_error([&] { parse_replay_state(env, "0,0,0"); }, "has 3 values");
  expect_error([&] { parse_replay_state(env, "0,0,0,nan"); }, "--state value 4 'nan' is not a finite number");
  expect_error([&] { parse_replay_state(env, "0,0,0,1e400"); }, "--state value 4");
  expect_error([&] { parse_replay_state(env, "0,0,0,1x"); }, "--state value 4");
  expect_error([&] { parse_replay_actions(env, "1,2"); }, "unknown action '2' at position 2");
  expect_error([&] { parse_replay_actions(env, "1,99999999999999999999"); }, "at position 2");
  expect_error([&] { parse_replay_actions(env, "1,"); }, "at position 2");
  Pendulum pendulum;
  EXPECT_DOUBLE_EQ(parse_replay_actions(pendulum, "0.5,-2")[1].value[0], -2.0);
  expect_error([&] { parse_replay_actions(pendulum, "0.5,inf"); }, "action 2");
}

TEST(ReplayInput, AStateWhoseTrajectoryOverflowsIsRejectedNamingTheStep) {
  CartPole env;
  expect_error([&] { replay_env(env, parse_replay_state(env, "0,0,0,1e300"), parse_replay_actions(env, "1,1")); },
               "step 1 from --state leaves the finite range");
  Pendulum pendulum;
  expect_error([&] {
    replay_env(pendulum, parse_replay_state(pendulum, "1e300,1e300"), parse_replay_actions(pendulum, "1"));
  }, "step 1");
  // A finite trajectory replays to the end of the episode.
  const auto steps = replay_env(env, parse_replay_state(env, "0,0,0.2,0"), parse_replay_actions(env, "1,1,1,1,1,1,1,1,1"));
  ASSERT_FALSE(steps.empty());
  EXPECT_TRUE(steps.back().result.terminated || steps.size() == 9u);
}

TEST(ReplayInput, AnAcrobotAngleGymnasiumCouldNotWrapIsRefusedNotLoopedOn) {
  // Gymnasium's wrap loops forever at an infinite angle and ~1e299 times at 1e300 (found by
  // tests/fuzz/fuzz_env_replay).
  std::unique_ptr<Env> env = make_env("acrobot");
  expect_error([&] { replay_env(*env, parse_replay_state(*env, "1e300,0,0,0"), parse_replay_actions(*env, "1")); },
               "expected |angle| <= 1e6");
  const auto ok = replay_env(*env, parse_replay_state(*env, "12.5,-7,0,0"), parse_replay_actions(*env, "1,1"));
  EXPECT_LE(std::abs(ok.back().state[0]), 3.1415926535897932);
}

}  // namespace
}  // namespace ar
