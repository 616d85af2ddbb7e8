#pragma once
// A polygon clipped to the unit disc: the exact area of the intersection (the weight of a Voronoi
// cell in Laine et al. 2007, slide "Computing VPL Intensities": "weight each VPL according to
// Voronoi area"), and its outline with the arcs drawn as short chords (for display only).
#include <vector>

namespace ml {

struct DiscVec {
    double x = 0.0, y = 0.0;
};

// Area of (polygon ∩ unit disc centred at the origin), exact up to floating point. The polygon is
// simple, counter-clockwise (a clockwise one gives the negated area), of any size; it may reach
// far outside the disc, touch it, or lie wholly inside or outside it.
double disc_polygon_area(const std::vector<DiscVec>& polygon);

// The outline of (convex polygon ∩ unit disc), counter-clockwise, with arcs of the circle split into
// chords of at most `max_arc_step` radians. Empty when they do not overlap.
std::vector<DiscVec> disc_polygon_outline(const std::vector<DiscVec>& polygon, double max_arc_step = 0.1);

}  // namespace ml
