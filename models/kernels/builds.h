#pragma once
/// \file
/// The per-instruction-set builds behind kernels::fast_tanh, kernels::mc_dropout_head,
/// kernels::small_mlp_forward and the optimizer kernels (optim.h), for
/// dispatch.cpp and for tests that check every build on any CPU. Call the avx2 ones only when
/// the CPU has AVX2 and FMA (cpu_has_avx2_fma()).

#include "models/kernels/optim.h"
#include "models/kernels/small_mlp.h"

#include <cstdint>

namespace ar::kernels {

bool cpu_has_avx2_fma();
bool cpu_has_avx512();

void tanh_avx2(const float* in, float* out, long n);
void tanh_generic(const float* in, float* out, long n);

void mc_head_avx2(const float* base, const float* a0, int64_t b_rows, int64_t h, const float* w1t,
                  const int32_t* drop_idx, const int64_t* drop_off, int64_t k_samples, const float* w_out,
                  const float* mask_last, const float* b_out, int64_t out_dim, float* out);
void mc_head_avx512(const float* base, const float* a0, int64_t b_rows, int64_t h, const float* w1t,
                    const int32_t* drop_idx, const int64_t* drop_off, int64_t k_samples, const float* w_out,
                    const float* mask_last, const float* b_out, int64_t out_dim, float* out);
// out must be a multiple of 16 (dense_affine checks).
void dense_affine_avx512(const float* x, int64_t rows, int64_t in, const float* wt, const float* bias, int64_t out,
                         float* y);
void mc_head_generic(const float* base, const float* a0, int64_t b_rows, int64_t h, const float* w1t,
                     const int32_t* drop_idx, const int64_t* drop_off, int64_t k_samples, const float* w_out,
                     const float* mask_last, const float* b_out, int64_t out_dim, float* out);

void small_mlp_avx2(const float* x, int64_t k, int64_t b, int64_t x_k_stride, const DenseLayer* layers,
                    int64_t n_layers, const float* const* masks, float* out);
void small_mlp_generic(const float* x, int64_t k, int64_t b, int64_t x_k_stride, const DenseLayer* layers,
                       int64_t n_layers, const float* const* masks, float* out);

void adam_step_fma(float* param, float* exp_avg, float* exp_avg_sq, const float* grad, int64_t n, const AdamScalars& s);
void adam_step_plain(float* param, float* exp_avg, float* exp_avg_sq, const float* grad, int64_t n,
                     const AdamScalars& s);
void soft_update_fma(float* target, const float* source, int64_t n, float keep, float tau);
void soft_update_plain(float* target, const float* source, int64_t n, float keep, float tau);
void tanh_backward_fma(float* dz, const float* dh, const float* act, int64_t n);
void tanh_backward_plain(float* dz, const float* dh, const float* act, int64_t n);

}  // namespace ar::kernels
