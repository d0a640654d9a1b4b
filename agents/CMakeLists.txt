# ar::agents — learners written against ar::framework (the Agent interface, the rollout
# component, the replay buffer). No rollout code lives here.
add_library(ar_agents STATIC
  agent_util.cpp
  ddpg.cpp
  dynaq.cpp
  model_learner.cpp
  registry.cpp
  vlearning.cpp)
add_library(ar::agents ALIAS ar_agents)
target_include_directories(ar_agents PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/adaptive_rollout>)
set_target_properties(ar_agents PROPERTIES EXPORT_NAME agents)
target_link_libraries(ar_agents PUBLIC ar::framework ar_deps)
ar_set_warnings(ar_agents)
ar_use_torch_pch(ar_agents)
