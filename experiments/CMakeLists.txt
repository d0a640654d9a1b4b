# Experiment mains: thin wrappers that parse flags and call the library.

# env_replay steps envs only: it links the torch-free ar::envs_core, so libtorch (0.7 s of static
# initialisation per process) is not even loaded. Check: ldd env_replay | grep torch prints nothing.
add_executable(env_replay env_replay.cpp)
target_link_libraries(env_replay PRIVATE ar::envs_core CLI11::CLI11)
ar_set_warnings(env_replay)

ar_add_main(fit_models fit_models.cpp)

# The default gnuplot scripts live next to the executables' tree, not in the sources: the mains
# look for <exe dir>/../share/adaptive_rollout/<script> (ar::executable_data_file), which is
# build/share/... here and share/... under an installed prefix.
foreach(script plot_paper_cartpole.gp plot_returns.gp plot_calibration.gp)
  configure_file(${script} ${PROJECT_BINARY_DIR}/share/adaptive_rollout/${script} COPYONLY)
endforeach()

ar_add_main(paper_cartpole paper_cartpole.cpp)

# compare_agents' body is a library function, so examples/custom_rule.cpp can register a rule of
# its own and run the same main.
add_library(ar_compare_agents STATIC compare_agents_main.cpp)
target_link_libraries(ar_compare_agents PUBLIC ar::agents ar::framework CLI11::CLI11)
ar_set_warnings(ar_compare_agents)
ar_use_torch_pch(ar_compare_agents)
set_target_properties(ar_compare_agents PROPERTIES EXPORT_NAME compare_agents)
add_library(ar::compare_agents ALIAS ar_compare_agents)
ar_add_main(compare_agents compare_agents.cpp)
target_link_libraries(compare_agents PRIVATE ar_compare_agents)

# Ground-truth calibration of a model-based agent's uncertainty (docs/calibration.md).
ar_add_main(calibrate_rollout calibrate_rollout.cpp)

# Speed of V-learning on the peer's workload (docs/performance.md).
ar_add_main(bench_vlearning bench_vlearning.cpp)
# The same for any registered agent, with where its learning time goes.
ar_add_main(bench_agents bench_agents.cpp)
# How the cost of a V-learning step grows with K, V's width, N, H and E (docs/performance.md).
ar_add_main(bench_cost_curves bench_cost_curves.cpp)

# Google Benchmark microbenchmarks of the hot pieces (docs/performance.md).
find_package(benchmark REQUIRED)
ar_add_main(bench_micro bench_micro.cpp)
target_link_libraries(bench_micro PRIVATE benchmark::benchmark)

# Installed with the package: compare_agents' library (a user's main registers its own agents and
# rules and calls ar::compare_agents_main), the mains and their gnuplot scripts.
if(AR_INSTALL)
install(TARGETS ar_compare_agents EXPORT adaptive_rolloutTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(FILES compare_agents_main.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/adaptive_rollout/experiments)
install(TARGETS paper_cartpole compare_agents calibrate_rollout fit_models env_replay bench_vlearning bench_agents RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES plot_paper_cartpole.gp plot_returns.gp plot_calibration.gp DESTINATION ${CMAKE_INSTALL_DATADIR}/adaptive_rollout)
endif()
