# ar::models — MC-dropout MLPs and the paper's f, r, V models. Knows nothing of agents or envs.
add_library(ar_models STATIC
  mlp.cpp
  normalizer.cpp
  models.cpp
  training.cpp)
add_library(ar::models ALIAS ar_models)
target_include_directories(ar_models PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
target_link_libraries(ar_models PUBLIC ar_deps)
ar_set_warnings(ar_models)
ar_use_torch_pch(ar_models)
