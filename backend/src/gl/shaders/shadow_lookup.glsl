// The shadow-map lookup (gl/shadow_maps.h; the face table is faces_of() there): the distance stored
// in the direction of offset = x - origin, and the texel's angular size for the slope bias.
layout(binding = 0) uniform sampler2D atlas;
uniform int atlas_columns;
uniform int map_resolution;

// (a, b, c, t_lo, tile, row0, rows) of faces_of(): hemicube 0..4, cube 5..10.
const vec3 kFaceA[11] = vec3[](vec3(0,0,1), vec3(1,0,0), vec3(-1,0,0), vec3(0,1,0), vec3(0,-1,0),
                               vec3(1,0,0), vec3(-1,0,0), vec3(0,1,0), vec3(0,-1,0), vec3(0,0,1), vec3(0,0,-1));
const vec3 kFaceB[11] = vec3[](vec3(1,0,0), vec3(0,1,0), vec3(0,-1,0), vec3(-1,0,0), vec3(1,0,0),
                               vec3(0,1,0), vec3(0,-1,0), vec3(-1,0,0), vec3(1,0,0), vec3(1,0,0), vec3(-1,0,0));
const vec3 kFaceC[11] = vec3[](vec3(0,1,0), vec3(0,0,1), vec3(0,0,1), vec3(0,0,1), vec3(0,0,1),
                               vec3(0,0,1), vec3(0,0,1), vec3(0,0,1), vec3(0,0,1), vec3(0,1,0), vec3(0,1,0));
const float kFaceTlo[11] = float[](-1, 0, 0, 0, 0, -1, -1, -1, -1, -1, -1);
const int kFaceTile[11] = int[](0, 1, 1, 2, 2, 0, 1, 2, 3, 4, 5);
const int kFaceRow0[11] = int[](0, 0, 1, 0, 1, 0, 0, 0, 0, 0, 0);
const int kFaceRows[11] = int[](2, 1, 1, 1, 1, 2, 2, 2, 2, 2, 2);

float fetch(int tile, vec2 st, float t_lo, int row0, int rows) {
    const int half_res = map_resolution / 2;
    const vec2 uv = vec2((st.x + 1.0) * 0.5 * float(map_resolution),
                         (st.y - t_lo) / (1.0 - t_lo) * float(rows * half_res));
    const ivec2 texel = clamp(ivec2(floor(uv)), ivec2(0), ivec2(map_resolution - 1, rows * half_res - 1));
    const ivec2 origin = ivec2((tile % atlas_columns) * map_resolution,
                               (tile / atlas_columns) * map_resolution + row0 * half_res);
    return texelFetch(atlas, origin + texel, 0).r;
}

// The stored distance towards `offset` (world, x - origin) in map m; `local` is offset in the map's frame.
float stored_distance(ShadowMap m, vec3 offset) {
    const vec3 l = vec3(dot(offset, m.t.xyz), dot(offset, m.b.xyz), dot(offset, m.n.xyz));
    const int projection = int(m.origin.w);
    const int first = int(m.t.w);
    if (projection == 0) {  // paraboloid
        const vec3 d = l / max(length(l), 1e-30);
        return fetch(first, d.xy / (1.0 + max(d.z, 0.0)), -1.0, 0, 2);
    }
    if (projection == 3) return fetch(first, l.xy / m.b.w, -1.0, 0, 2);  // orthographic
    // hemicube or cube: the face that l points at most directly
    const int lo = projection == 1 ? 0 : 5, hi = projection == 1 ? 5 : 11;
    int face = lo;
    float best = -1e30;
    for (int f = lo; f < hi; ++f) {
        const float w = dot(l, kFaceA[f]);
        if (w > best) { best = w; face = f; }
    }
    const vec2 st = vec2(dot(l, kFaceB[face]), dot(l, kFaceC[face])) / max(best, 1e-30);
    return fetch(first + kFaceTile[face], st, kFaceTlo[face], kFaceRow0[face], kFaceRows[face]);
}
