# Experiment mains: thin wrappers that parse flags and call the library.
find_package(CLI11 REQUIRED)

function(ar_add_main name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE ar::agents ar::framework CLI11::CLI11)
  ar_set_warnings(${name})
  ar_use_torch_pch(${name})
endfunction()

# env_replay steps envs only: it links the torch-free ar::envs_core, so libtorch (0.7 s of static
# initialisation per process) is not even loaded. Check: ldd env_replay | grep torch prints nothing.
add_executable(env_replay env_replay.cpp)
target_link_libraries(env_replay PRIVATE ar::envs_core CLI11::CLI11)
ar_set_warnings(env_replay)

ar_add_main(fit_models fit_models.cpp)

ar_add_main(paper_cartpole paper_cartpole.cpp)
target_compile_definitions(paper_cartpole PRIVATE AR_PLOT_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/plot_paper_cartpole.gp")
