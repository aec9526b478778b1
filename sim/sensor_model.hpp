#pragma once
/// \file sensor_model.hpp
/// What the synthetic camera's sensor does to a perfect render: `ideal` (the z-buffer with
/// Gaussian noise along the ray and grazing-angle dropouts, SynthConfig's keys) or
/// `structured_light`, a projector beside the camera with the artefacts of such a camera
/// (sim/structured_light.hpp implements them; docs/sensor.md explains each default).
///
/// The defaults are those of a Zivid One+ Medium-like camera 1 m above the bin: the public
/// Zivid documentation places the projector along the camera's +x axis, with the optical axes of
/// camera and projector angled towards each other; the figures not found in public datasheets
/// are derived from the geometry and marked so in docs/sensor.md.

#include <string>

#include "core/describe.hpp"

namespace binpick {

/// The structured-light sensor model's parameters, one per effect. Each effect is off at its
/// neutral value (shadows false, fractions, noise, lobes, bias and step 0), so that one effect
/// can be studied alone.
struct SensorModel {
  std::string kind = "ideal";  ///< ideal | structured_light
  // Projector: its pose in the camera frame.
  double projector_baseline_mm = 150.0;  ///< projector centre on the camera's +x axis
  double projector_toe_in_deg = 8.53;    ///< projector axis turned towards the camera's axis
  bool shadows = true;                   ///< no return where the projector cannot see the point
  // Mixed ("flying") pixels across depth discontinuities.
  double mixed_pixel_fraction = 0.5;  ///< share of the pixels beside a jump that are mixed
  double mixed_pixel_jump_mm = 3.0;   ///< a 4-neighbour this far off the pixel's plane: a jump
  // Depth noise: sigma = noise_at_1m_mm (z / 1 m)^2 (1 + gain theta^2 / (pi/2 - theta)^2).
  double noise_at_1m_mm = 0.15;        ///< 1 sigma along the ray at 1 m, normal incidence
  double noise_incidence_gain = 0.25;  ///< growth with the incidence angle theta
  // Specular highlights: the mirror direction of the projector ray within the lobe saturates.
  std::string part_material = "machined";    ///< matte | machined | polished (the bin is matte)
  double specular_lobe_matte_deg = 0.0;      ///< lobe half-angle of matte surfaces (0: none)
  double specular_lobe_machined_deg = 3.0;   ///< of machined metal
  double specular_lobe_polished_deg = 10.0;  ///< of polished metal
  // Multipath in concave corners.
  double multipath_radius_mm = 15.0;          ///< surfaces this close that face the point light it
  double multipath_bias_mm = 0.3;             ///< push away from the camera at full strength
  double multipath_spurious_fraction = 0.05;  ///< chance of a spurious point at full strength
  double multipath_spurious_mm = 5.0;         ///< spurious points lie up to this far behind
  // Depth quantization.
  double quantization_mm = 0.05;  ///< depth (camera z) is a multiple of this (0: none)
};

/// Ranges: a projector beside a camera sits within a metre of it and turns less than 45 deg;
/// a noise beyond 10 mm is no camera's; a lobe of 90 deg is a whole hemisphere.
template <class V>
void describe(V& v, SensorModel& c) {
  BINPICK_KEY(v, c, kind, "", OneOf{"ideal", "structured_light"},
              "ideal: z-buffer + noise_mm + grazing dropout | structured_light: the keys below");
  BINPICK_KEY(v, c, projector_baseline_mm, "mm", Range{-1000, 1000},
              "projector centre on the camera's x axis (+x: as on a Zivid)");
  BINPICK_KEY(v, c, projector_toe_in_deg, "deg", Range{-45, 45},
              "projector axis turned towards the camera's (axes cross at baseline / tan)");
  BINPICK_KEY(v, c, shadows, "", Any{},
              "no return where the projector cannot see the point (shadows beside steps)");
  BINPICK_KEY(v, c, mixed_pixel_fraction, "", Range{0, 1},
              "share of the pixels beside a depth jump that return a depth between the two sides");
  BINPICK_KEY(v, c, mixed_pixel_jump_mm, "mm", Range{0.1, 1000},
              "a 4-neighbour this far off the pixel's surface plane is across a depth edge");
  BINPICK_KEY(v, c, noise_at_1m_mm, "mm", Range{0, 10},
              "depth noise at 1 m and normal incidence, 1 sigma along the ray; grows as z^2");
  BINPICK_KEY(v, c, noise_incidence_gain, "", Range{0, 100},
              "noise factor 1 + gain theta^2 / (90 deg - theta)^2 at incidence theta");
  BINPICK_KEY(v, c, part_material, "", OneOf{"matte", "machined", "polished"},
              "the parts' surface, for specular highlights (the bin is matte)");
  BINPICK_KEY(v, c, specular_lobe_matte_deg, "deg", Range{0, 90},
              "matte: a return saturates where the mirrored projector ray is this close to the "
              "camera ray (0: never)");
  BINPICK_KEY(v, c, specular_lobe_machined_deg, "deg", Range{0, 90}, "the same for machined metal");
  BINPICK_KEY(v, c, specular_lobe_polished_deg, "deg", Range{0, 90}, "the same for polished metal");
  BINPICK_KEY(v, c, multipath_radius_mm, "mm", Range{0.1, 1000},
              "multipath: surfaces within this distance that face the point light it");
  BINPICK_KEY(v, c, multipath_bias_mm, "mm", Range{0, 100},
              "multipath: push away from the camera in a full concave corner");
  BINPICK_KEY(v, c, multipath_spurious_fraction, "", Range{0, 1},
              "multipath: chance of a spurious point in a full concave corner");
  BINPICK_KEY(v, c, multipath_spurious_mm, "mm", Range{0, 1000},
              "multipath: a spurious point lies up to this far behind the surface");
  BINPICK_KEY(v, c, quantization_mm, "mm", Range{0, 100},
              "depth step: camera z is rounded to a multiple of it (0: none)");
}

}  // namespace binpick
