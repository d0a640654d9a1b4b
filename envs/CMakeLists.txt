# ar::envs — environments.
#
# Two targets, one folder: ar::envs_core is the torch-free part (the Env interface, the
# dynamics in Eigen/double, make_env), and ar::envs adds what touches torch (tensor conversion
# and the batched termination functions used inside imagined rollouts). Tools that only step
# envs, such as env_replay, link ar::envs_core and never load libtorch (whose static
# initialisation costs ~0.7 s per process; torch's CMake config forces --no-as-needed).
add_library(ar_envs_core STATIC
  env.cpp
  cartpole.cpp
  classic.cpp
  registry.cpp
  replay_input.cpp)
add_library(ar::envs_core ALIAS ar_envs_core)
target_include_directories(ar_envs_core PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/adaptive_rollout>)
set_target_properties(ar_envs_core PROPERTIES EXPORT_NAME envs_core)
target_link_libraries(ar_envs_core PUBLIC Eigen3::Eigen)
# Env steps must round exactly like Gymnasium's Python: no fused multiply-add contraction.
target_compile_options(ar_envs_core PRIVATE -ffp-contract=off)
ar_set_warnings(ar_envs_core)

add_library(ar_envs STATIC
  tensor.cpp
  termination.cpp)
add_library(ar::envs ALIAS ar_envs)
set_target_properties(ar_envs PROPERTIES EXPORT_NAME envs)
target_link_libraries(ar_envs PUBLIC ar_envs_core ar_deps)
ar_set_warnings(ar_envs)
ar_use_torch_pch(ar_envs)
