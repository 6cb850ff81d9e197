// C++ side of src/bridge/optim.rs: copies plain Rust structs into the optimize layer's
// types (cpp/optimize/Problems.h), calls it, copies the results back.
#pragma once

#include <cstdint>

#include "rust/cxx.h"

namespace sfgslam::bridge::optim {

struct Camera;
struct PoseObservation;
struct BaPose;
struct BaPoint;
struct BaObservation;
struct BaOptions;
struct GraphEdge;
struct Sim3Match;
struct Similarity;

int32_t optimize_pose(const Camera& cam, rust::Slice<double> tcw,
                      rust::Slice<PoseObservation> obs);
bool bundle_adjust(const Camera& cam, rust::Slice<BaPose> poses, rust::Slice<BaPoint> points,
                   rust::Slice<BaObservation> obs, const BaOptions& options);
void optimize_essential_graph(rust::Slice<BaPose> poses, rust::Slice<const GraphEdge> edges,
                              bool fix_scale, rust::Vec<double>& scales, int32_t iterations);
int32_t optimize_sim3(const Camera& cam1, const Camera& cam2, Similarity& s12,
                      rust::Slice<Sim3Match> matches, bool fix_scale, double chi2);
double max_jacobian_error(uint32_t seed, int32_t trials);

}  // namespace sfgslam::bridge::optim
