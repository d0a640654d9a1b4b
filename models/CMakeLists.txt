# ar::models — MC-dropout MLPs and the paper's f, r, V models. Knows nothing of agents or envs.
add_library(ar_models STATIC
  mlp.cpp
  normalizer.cpp
  models.cpp
  training.cpp
  state.cpp
  kernels/dispatch.cpp
  kernels/tanh_avx2.cpp
  kernels/tanh_generic.cpp
  kernels/mc_head_avx2.cpp
  kernels/mc_head_generic.cpp
  kernels/mc_head_avx512.cpp
  kernels/dense_avx512.cpp
  kernels/small_mlp_avx2.cpp
  kernels/small_mlp_generic.cpp
  kernels/optim_fma.cpp
  kernels/optim_plain.cpp
  kernels/elementwise.cpp
  kernels/blas.cpp
  kernels/dropout.cpp)
add_library(ar::models ALIAS ar_models)
target_include_directories(ar_models PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/adaptive_rollout>)
set_target_properties(ar_models PROPERTIES EXPORT_NAME models)
target_link_libraries(ar_models PUBLIC ar_deps PRIVATE ${CMAKE_DL_LIBS})
ar_set_warnings(ar_models)
ar_use_torch_pch(ar_models)
# The kernels include no torch header: no PCH (whose flags they could not match anyway), -O3 for
# the vectoriser (-fno-trapping-math lets it turn the clamps into selects; unroll-and-jam turned
# the dropped-unit loop into scalar code, 3x slower), and AVX2+FMA for the
# builds that dispatch.cpp picks at run time when the CPU has them.
set(AR_KERNEL_SOURCES kernels/dispatch.cpp kernels/tanh_avx2.cpp kernels/tanh_generic.cpp kernels/mc_head_avx2.cpp
  kernels/mc_head_generic.cpp kernels/mc_head_avx512.cpp kernels/dense_avx512.cpp kernels/small_mlp_avx2.cpp kernels/small_mlp_generic.cpp
  kernels/optim_fma.cpp kernels/optim_plain.cpp kernels/elementwise.cpp kernels/blas.cpp kernels/dropout.cpp)
set_source_files_properties(${AR_KERNEL_SOURCES} PROPERTIES SKIP_PRECOMPILE_HEADERS ON COMPILE_OPTIONS "-O3;-fno-trapping-math;-fno-loop-unroll-and-jam;-Wno-psabi")
set_property(SOURCE kernels/tanh_avx2.cpp kernels/mc_head_avx2.cpp kernels/small_mlp_avx2.cpp APPEND PROPERTY COMPILE_OPTIONS "-mavx2;-mfma")
# The optimizer and normalizer kernels round exactly as libtorch's ops: no contraction but the
# written ones;
# -fno-math-errno lets sqrt vectorise (its argument is never negative).
set_property(SOURCE kernels/optim_fma.cpp kernels/optim_plain.cpp kernels/elementwise.cpp APPEND PROPERTY COMPILE_OPTIONS "-ffp-contract=off;-fno-math-errno")
set_property(SOURCE kernels/optim_fma.cpp APPEND PROPERTY COMPILE_OPTIONS "-mavx2;-mfma")
set_property(SOURCE kernels/mc_head_avx512.cpp kernels/dense_avx512.cpp APPEND PROPERTY COMPILE_OPTIONS "-mavx2;-mfma;-mavx512f;-mavx512vl;-mprefer-vector-width=512")
