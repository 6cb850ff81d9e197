// The C++ side of the Rust bridge: thin wrappers that turn plain slices into
// cv::Mat views and call into the core. No algorithm lives here.
#pragma once

#include <cstdint>

#include "rust/cxx.h"

namespace sfgslam::bridge {

struct MaskCount;

MaskCount orb_mask_count(rust::Slice<const uint8_t> gray, uint32_t width, uint32_t height,
                         rust::Slice<const uint8_t> mask, uint32_t n_features);

}  // namespace sfgslam::bridge
