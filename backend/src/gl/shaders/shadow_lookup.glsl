// The shadow-map lookup (gl/shadow_maps.h; the face table is faces_of() there): the distance stored
// in the direction of offset = x - origin, and the texel's angular size for the slope bias.
// The atlas as a storage buffer (plain loads: far cheaper than texel fetches on a CPU driver), or as a
// texture where it is larger than a storage buffer may be.
#ifdef ATLAS_IN_BUFFER
layout(std430, binding = 6) readonly buffer AtlasData { float atlas_data[]; };
uniform int atlas_width;
float atlas_at(ivec2 p) { return atlas_data[p.y * atlas_width + p.x]; }
#else
layout(binding = 0) uniform sampler2D atlas;
float atlas_at(ivec2 p) { return texelFetch(atlas, p, 0).r; }
#endif
uniform int atlas_columns;
uniform int map_resolution;

float fetch(int tile, vec2 st, float t_lo, int row0, int rows) {
    const int half_res = map_resolution / 2;
    const vec2 uv = vec2((st.x + 1.0) * 0.5 * float(map_resolution),
                         (st.y - t_lo) / (1.0 - t_lo) * float(rows * half_res));
    const ivec2 texel = clamp(ivec2(floor(uv)), ivec2(0), ivec2(map_resolution - 1, rows * half_res - 1));
    const ivec2 origin = ivec2((tile % atlas_columns) * map_resolution,
                               (tile / atlas_columns) * map_resolution + row0 * half_res);
    return atlas_at(origin + texel);
}

// The stored distance towards `offset` (world, x - origin) in map m, whose projection is
// `projection` (m.origin.w): a caller that knows it at compile time passes it as a constant, and the
// other projections' code folds away (a CPU driver runs both sides of a branch it cannot prove uniform).
float stored_distance(ShadowMap m, vec3 offset, int projection) {
    const vec3 l = vec3(dot(offset, m.t.xyz), dot(offset, m.b.xyz), dot(offset, m.n.xyz));
    const int first = int(m.t.w);
    if (projection == 0) {  // paraboloid
        const vec3 d = l / max(length(l), 1e-30);
        return fetch(first, d.xy / (1.0 + max(d.z, 0.0)), -1.0, 0, 2);
    }
    if (projection == 3) return fetch(first, l.xy / m.b.w, -1.0, 0, 2);  // orthographic
    // hemicube or cube: the face that l points at most directly, with faces_of()'s axes, chosen by
    // selects and fetched once (on a SIMD CPU driver both sides of a branch run, and a table indexed
    // per pixel is a gather per lane)
    const vec3 a = abs(l);
    const bool cube = projection == 2;
    const bool z_face = a.z >= a.x && a.z >= a.y && (l.z > 0.0 || cube);
    const bool x_face = !z_face && a.x >= a.y;
    const float w = z_face ? a.z : x_face ? a.x : a.y;
    const vec2 st = (z_face ? vec2(l.z > 0.0 ? l.x : -l.x, l.y)
                     : x_face ? vec2(l.x > 0.0 ? l.y : -l.y, l.z)
                              : vec2(l.y > 0.0 ? -l.x : l.x, l.z)) / max(w, 1e-30);
    const bool positive = z_face ? l.z > 0.0 : x_face ? l.x > 0.0 : l.y > 0.0;
    const int cube_tile = (z_face ? 4 : x_face ? 0 : 2) + (positive ? 0 : 1);
    const int hemi_tile = z_face ? 0 : x_face ? 1 : 2;
    const bool half_face = !cube && !z_face;
    return fetch(first + (cube ? cube_tile : hemi_tile), st, half_face ? 0.0 : -1.0, half_face && !positive ? 1 : 0,
                 half_face ? 1 : 2);
}
