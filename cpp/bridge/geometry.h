// C++ side of src/bridge/geometry.rs: slices in, plain vectors, calls into
// cpp/Initializer and cpp/Sim3Solver. No algorithm lives here.
#pragma once

#include <array>
#include <cstdint>

#include "rust/cxx.h"

namespace sfgslam::bridge::geometry {

struct InitializerResult;
struct Sim3Result;

InitializerResult initialize(rust::Slice<const float> ref_keys, rust::Slice<const float> cur_keys,
                             rust::Slice<const uint8_t> ref_masked,
                             rust::Slice<const uint8_t> cur_masked,
                             rust::Slice<const uint32_t> matches, std::array<double, 4> k,
                             double sigma, int32_t iterations, uint64_t seed);

Sim3Result solve_sim3(rust::Slice<const double> points1, rust::Slice<const double> points2,
                      rust::Slice<const double> sigma2_1, rust::Slice<const double> sigma2_2,
                      std::array<double, 4> k1, std::array<double, 4> k2, bool fix_scale,
                      double probability, int32_t min_inliers, int32_t max_iterations,
                      uint64_t seed);

}  // namespace sfgslam::bridge::geometry
