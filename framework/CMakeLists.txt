# ar::framework — what every agent shares: replay, seeding, runtime settings (and, from the
# rollout issue on, the rollout component and the training loop). Depends on envs and models.
add_library(ar_framework STATIC
  calibration.cpp
  experiment.cpp
  horizon_rules.cpp
  io.cpp
  labels.cpp
  loop.cpp
  particles.cpp
  replay.cpp
  rollout.cpp
  runtime.cpp
  seeding.cpp)
add_library(ar::framework ALIAS ar_framework)
target_include_directories(ar_framework PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/adaptive_rollout>)
set_target_properties(ar_framework PROPERTIES EXPORT_NAME framework)
target_link_libraries(ar_framework PUBLIC ar::envs ar::models ar_deps)
ar_set_warnings(ar_framework)
ar_use_torch_pch(ar_framework)
