// Hair masks of a synthetic capture: every pixel that a strand passes through where the head
// does not hide it, united with the path tracer's coverage. Fibres are far thinner than a pixel,
// so a coverage threshold alone would drop lone strands; rasterising the strand centre lines
// keeps them, as a matting artist would.
#pragma once

#include "core/capture/camera.h"
#include "core/capture/image_io.h"
#include "core/geometry/strands.h"
#include "core/render/hair_scene.h"

namespace groomlight::synth {

/// One-channel 0/1 mask. `head_only` (a scene with the head and no strands, or null) hides
/// strand points behind the head; `coverage` (an RGBA render, or null) adds pixels whose alpha
/// is positive.
capture::Image RasterizeHairMask(const geometry::StrandSet& strands, const render::HairScene* head_only,
                                 const capture::Camera& camera, const capture::Image* coverage);

}  // namespace groomlight::synth
