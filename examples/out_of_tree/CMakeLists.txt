# A project of its own, built against an installed adaptive_rollout (docs/writing-an-agent.md):
#   cmake --install build --prefix "$PWD/prefix"
#   cmake -S examples/out_of_tree -B build-oot -DCMAKE_PREFIX_PATH="$PWD/prefix"
#   cmake --build build-oot && build-oot/expected_sarsa --agent expected-sarsa --strategies none,value-threshold
cmake_minimum_required(VERSION 3.18)
project(ar_out_of_tree LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(adaptive_rollout 0.1 CONFIG REQUIRED)

add_executable(expected_sarsa expected_sarsa.cpp)
# ar::compare_agents: the compare_agents main as a function; ar::agents brings everything else.
target_link_libraries(expected_sarsa PRIVATE ar::compare_agents ar::agents)
