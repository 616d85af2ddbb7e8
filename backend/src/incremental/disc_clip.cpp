#include "incremental/disc_clip.h"

#include <algorithm>
#include <cmath>

namespace ml {
namespace {

double cross(DiscVec a, DiscVec b) { return a.x * b.y - a.y * b.x; }
double dot(DiscVec a, DiscVec b) { return a.x * b.x + a.y * b.y; }
DiscVec lerp(DiscVec a, DiscVec b, double t) { return {a.x + t * (b.x - a.x), a.y + t * (b.y - a.y)}; }

// The parameters t in (0, 1) where segment a + t (b - a) crosses the unit circle, increasing.
// |a + t d|^2 = 1: t^2 |d|^2 + 2 t (a.d) + |a|^2 - 1 = 0, solved without cancellation
// (q = -(B + sign(B) sqrt(B^2 - AC)), roots q / A and C / q).
int circle_crossings(DiscVec a, DiscVec b, double t[2]) {
    const DiscVec d{b.x - a.x, b.y - a.y};
    const double A = dot(d, d), B = dot(a, d), C = dot(a, a) - 1.0;
    if (!(A > 0.0)) return 0;
    const double disc = B * B - A * C;
    if (!(disc > 0.0)) return 0;  // misses or touches the circle: no sub-segment changes side
    const double q = -(B + std::copysign(std::sqrt(disc), B));
    double r0 = q / A, r1 = q != 0.0 ? C / q : -r0;
    if (r0 > r1) std::swap(r0, r1);
    int n = 0;
    for (double r : {r0, r1})
        if (r > 0.0 && r < 1.0) t[n++] = r;
    return n;
}

// Edge a -> b cut at its circle crossings into pieces that lie wholly inside or wholly outside
// the disc; calls piece(p, q, inside) for each, in order.
template <class Piece>
void split_edge(DiscVec a, DiscVec b, Piece&& piece) {
    double t[2];
    const int n = circle_crossings(a, b, t);
    double ts[4] = {0.0, 0.0, 0.0, 1.0};
    int m = 1;
    for (int i = 0; i < n; ++i) ts[m++] = t[i];
    ts[m++] = 1.0;
    if (n == 0) {
        // No crossing: the edge lies inside (both ends inside or on the rim) or outside, a tangent
        // or an end on the rim included (a midpoint test would misjudge a tangent edge).
        piece(a, b, dot(a, a) <= 1.0 && dot(b, b) <= 1.0);
        return;
    }
    for (int i = 0; i + 1 < m; ++i) {
        const DiscVec p = lerp(a, b, ts[i]), q = lerp(a, b, ts[i + 1]);
        const DiscVec mid = lerp(a, b, 0.5 * (ts[i] + ts[i + 1]));
        piece(p, q, dot(mid, mid) < 1.0);
    }
}

}  // namespace

// The polygon ∩ disc as the signed sum, over edges (a, b), of (triangle O a b) ∩ disc: a piece of
// the edge inside the disc adds its triangle with O, (p x q) / 2; a piece outside adds the circular
// sector between the rays O p and O q, angle(p, q) / 2 (Green's theorem on the clipped boundary).
double disc_polygon_area(const std::vector<DiscVec>& polygon) {
    const size_t n = polygon.size();
    if (n < 3) return 0.0;
    double area = 0.0;
    for (size_t i = 0; i < n; ++i) {
        const DiscVec a = polygon[i], b = polygon[(i + 1) % n];
        split_edge(a, b, [&](DiscVec p, DiscVec q, bool inside) {
            area += inside ? 0.5 * cross(p, q) : 0.5 * std::atan2(cross(p, q), dot(p, q));
        });
    }
    return area;
}

std::vector<DiscVec> disc_polygon_outline(const std::vector<DiscVec>& polygon, double max_arc_step) {
    std::vector<DiscVec> out;
    const size_t n = polygon.size();
    if (n < 3) return out;
    max_arc_step = std::max(max_arc_step, 1e-3);
    bool any_inside = false;
    for (size_t i = 0; i < n; ++i) {
        const DiscVec a = polygon[i], b = polygon[(i + 1) % n];
        split_edge(a, b, [&](DiscVec p, DiscVec q, bool inside) {
            if (inside) {
                any_inside = true;
                out.push_back(p);
                return;
            }
            // Outside: the arc from the direction of p to that of q (the short way round, as the
            // sector of the area formula), as chords.
            const double a0 = std::atan2(p.y, p.x);
            const double sweep = std::atan2(cross(p, q), dot(p, q));
            const int steps = std::max(1, int(std::ceil(std::abs(sweep) / max_arc_step)));
            for (int k = 0; k < steps; ++k) {
                const double angle = a0 + sweep * double(k) / steps;
                out.push_back({std::cos(angle), std::sin(angle)});
            }
        });
    }
    // A polygon wholly outside the disc but around it gives the whole circle; one beside it gives
    // arcs that cancel (zero area): no outline.
    if (!any_inside && std::abs(disc_polygon_area(polygon)) < 1e-12) out.clear();
    return out;
}

}  // namespace ml
