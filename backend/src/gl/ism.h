#pragma once
// Imperfect shadow maps (Ritschel et al. 2008; the lecture's "Imperfect Shadow Maps"): low-quality
// paraboloid depth maps for many VPLs at once, made from points instead of triangles. A pool of
// points is spread over the surfaces in proportion to area once; each VPL splats its own subset of it
// (a different one per VPL, as the slide says) into its tile of one atlas, one texel per point, and
// pull-push fills the holes the sparse points leave, per tile. The result is a ShadowMapAtlas of
// paraboloid maps, read by the same deferred gather as the classic maps.
#include <cstdint>
#include <vector>

#include "gl/shadow_maps.h"
#include "scene/scene.h"

namespace ml::gl {

// Points on the scene's triangles, area-weighted (zero-area triangles get none); xyz per point.
struct IsmPoints {
    std::vector<float> xyz;
    size_t count() const { return xyz.size() / 3; }
    size_t bytes() const { return xyz.size() * sizeof(float); }
};
IsmPoints make_ism_points(const Scene& scene, size_t count, uint64_t seed);

struct IsmSettings {
    int resolution = 32;         // a tile's side (a power of two: pull-push halves it to 1)
    int points_per_vpl = 8192;   // VPL i splats points [i * n, (i + 1) * n) of the pool (modulo its size)
    bool pull_push = true;
};

// The ISM atlas of paraboloid `casters` (GL thread inside; call from any thread): `distances` after
// pull-push; also the raw splats and the pyramid. Throws std::invalid_argument naming `vpls` when the
// atlas would exceed the device's largest texture.
struct IsmAtlas {
    ShadowMapAtlas atlas;
    std::vector<float> raw;      // before pull-push, GL order like atlas.distances
    std::vector<float> pyramid;  // the pull levels, finest first, each (width >> l) x (height >> l)
    int levels = 0;
    uint64_t points_splatted = 0;
    double splat_ms = 0.0, pull_push_ms = 0.0;
    size_t bytes() const { return atlas.bytes() + (raw.size() + pyramid.size()) * sizeof(float); }
};
IsmAtlas render_ism(const Scene& scene, const IsmPoints& points, std::vector<ShadowCaster> casters,
                    const IsmSettings& settings);

// Pull-push on an atlas of square power-of-two tiles (GL order), in place: holes (values >= 1e37, no
// point there) take the mean of the valid texels of the coarsest level below that has one, never
// crossing a tile's border. Returns the pyramid (finest first). Exposed for the tests.
std::vector<float> pull_push(std::vector<float>& distances, int width, int height, int tile, int& levels);

}  // namespace ml::gl
