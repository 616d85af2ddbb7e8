#pragma once
// The moving light of Incremental Instant Radiosity: one 180-degree cosine-falloff spot (Laine et
// al. 2007 treat that light; slide "2D Domain for VPLs"), I(w) = I0 max(0, cos theta), whose pose
// follows a path through a static scene, one pose per frame index.
#include <cstdint>
#include <string>

#include "incremental/nusselt.h"
#include "scene/scene.h"

namespace ml {

// The spot a scene gives: its first spot light (a glTF cone is read as the cosine spot: the
// method is defined for that light), else its first point light aimed down (-y), else its area
// lights as one spot of their power at their power-weighted centre, aimed along their mean normal
// (a small Lambertian emitter is a cosine spot from afar), else a black spot under the top of the
// scene's bounds.
struct SceneSpot {
    SpotPose pose;
    vec3 intensity{0.0f};  // I0 in W/sr on the axis; the spot's power is pi I0
    std::string source;    // where it came from, for the stats
};
SceneSpot scene_spot(const Scene& scene);

enum class SpotPathKind { orbit, swing, fixed };

struct SpotPath {
    SpotPathKind kind = SpotPathKind::orbit;
    // orbit: the spot circles, its axis fixed, in the plane normal to its axis, through its scene
    // position at frame 0; radius as a fraction of the scene's bounding-box diagonal.
    float radius = 0.1f;
    // swing: the spot stays put and its axis tilts by swing_deg * sin(2 pi frame / period) about
    // its frame's first tangent.
    float swing_deg = 45.0f;
    double period = 120.0;  // frames per cycle
    uint32_t hold = 0;      // from this frame on the light keeps its pose (0: it never stops)
};

SpotPathKind parse_spot_path(const std::string& name);  // orbit | swing | static
SpotPose spot_pose(const SceneSpot& spot, const SpotPath& path, float scene_diagonal, uint32_t frame);

// The light as the gather sees it: a punctual spot with the cosine falloff.
PunctualLight spot_light(const SpotPose& pose, vec3 intensity);

}  // namespace ml
