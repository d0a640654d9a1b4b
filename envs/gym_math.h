#pragma once
/// \file
/// Arithmetic helpers that reproduce what Gymnasium's Python computes, bit for bit.

namespace ar {

/// `x**2` as numpy float64 computes it: libm's pow(x, 2.0). glibc's pow is not always the
/// correctly rounded square: it differs from x * x in about 1 of 1000 random arguments
/// (measured: 249 of 300000), and that last bit grows along a trajectory.
double gym_square(double x);

}  // namespace ar
