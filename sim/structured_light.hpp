#pragma once
/// \file structured_light.hpp
/// The structured-light sensor model (sim/sensor_model.hpp) applied to a z-buffer render: a
/// projector beside the camera, its shadows, mixed pixels at depth edges, depth noise growing
/// with distance and incidence, grazing and specular dropouts, multipath in concave corners and
/// depth quantization. renderScene (sim/synth.hpp) calls it for `sensor.kind: structured_light`.

#include <cstdint>
#include <vector>

#include "cloud/raster.hpp"
#include "cloud/types.hpp"
#include "sim/sensor_model.hpp"

namespace binpick {

/// The projector's pose in the camera frame: centre at (baseline, 0, 0), axis turned about the
/// camera's y axis by the toe-in angle towards the camera's axis (the two axes cross at
/// z = baseline / tan(toe-in)).
Eigen::Isometry3d projectorPose(const SensorModel& sensor);

/// One render as the sensor sees it: every triangle in the camera frame, and per pixel of K
/// the z-buffer depth (camera z, infinity where nothing) and the index of the nearest triangle
/// (-1 where nothing).
struct ZBuffer {
  const std::vector<CamTriangle>& triangles;
  const std::vector<double>& depth;
  const std::vector<int>& winner;
  const Intrinsics& K;
};

/// Grazing-angle dropout, as SynthConfig gives it: the chance of a dropout rises linearly from 0
/// at `start_rad` to 1 at `full_rad` of incidence (the larger of the camera's and the
/// projector's incidence here).
struct GrazingDropout {
  double start_rad;
  double full_rad;
};

/// Writes the structured-light camera's returns of `render` into `cloud` (organized, K's size,
/// NaN where no return), deterministic for `seed`. Triangles owned by a part (owner >= 0) are
/// of sensor.part_material, the bin's (owner -1) matte. The effects, in the order applied:
///  1. shadows: no return where the projector's own z-buffer (rendered at the camera's focal
///     length over a 1.25x larger image) holds a nearer surface on the projector's ray;
///  2. grazing dropout by the larger of the two incidence angles;
///  3. specular saturation: no return where the projector ray mirrored about the normal lies
///     within the material's lobe of the ray to the camera;
///  4. mixed pixels: a pixel with a return whose 4-neighbour with a return lies more than
///     mixed_pixel_jump_mm off the pixel's surface plane (a depth edge, not a steep face) is,
///     with chance mixed_pixel_fraction, given
///     z = z_self + w (z_neighbour - z_self), w uniform in [0.05, 0.95] (the share of its
///     footprint on the other side of the edge, unknown at pixel-centre sampling);
///  5. multipath: the strength s in [0, 1] of a pixel is the largest min(1, 2 c_p c_q) (1 - d / r)
///  over
///     surface points q within r = multipath_radius_mm (sampled on rings in the image) that
///     face point p and that p faces (c_p = n_p . (q - p) / d > 0, c_q = n_q . (p - q) / d > 0);
///     the point moves s * multipath_bias_mm along its ray away from the camera, and with chance
///     s * multipath_spurious_fraction it is a spurious point up to multipath_spurious_mm behind;
///     a convex edge has no such pair, a concave corner does;
///  6. noise along the ray, 1 sigma noise_at_1m_mm (z / 1000 mm)^2 (1 + gain th^2 / (pi/2 - th)^2)
///     with th the camera incidence (sigma ~ z^2 / (f b) of triangulation; the incidence term is
///     the form of Nguyen, Izadi & Lovell 2012, "Modeling Kinect sensor noise", 3DIMPVT);
///  7. quantization of the camera z to multiples of quantization_mm.
void structuredLightReturns(const ZBuffer& render, const SensorModel& sensor,
                            const GrazingDropout& grazing, std::uint64_t seed, Cloud& cloud);

}  // namespace binpick
