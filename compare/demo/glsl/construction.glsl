// The Sierpinski construction caught part way: the folding DE of
// scenes/glsl/sierpinski.glsl (included below; it defines foldSierpinski
// and sdTetra) with one more fold-and-scale step joining at the front.
//
// Level k+1 is level k seen through one more "fold by x+y=0, x+z=0, y+z=0,
// then scale by 2 about (1,1,1)", applied to p BEFORE the k folds already
// there. Each new operation therefore joins ahead of the ones before it: the
// scale first, then the y+z, x+z and x+y planes (the loop's order, reversed),
// and each of them is a plain world-space plane you can draw.
//
// u_step says how far the joining step has come:
//   0  nothing yet (level u_levels exactly)
//   1  the scale, by u_scale in [1, 2]
//   2  the scale, then plane y+z at offset u_offset[0] sliding in to 0
//   3  ... and plane x+z at u_offset[1]
//   4  ... and plane x+y at u_offset[2]
// A plane not yet joined is ignored; a plane at offset c reflects the points
// with dot(p, normal) < c across dot(p, normal) = c, so at c = 0 it is the
// loop's own fold.

#include "sierpinski.glsl"
uniform int u_levels;
uniform int u_step;
uniform float u_scale;
uniform vec3 u_offset;

const float INV_SQRT2 = 0.70710678118654752;
const vec3 FOLD_NORMAL[3] = vec3[3](
    vec3(0.0, INV_SQRT2, INV_SQRT2),   // y+z, joined at step 2
    vec3(INV_SQRT2, 0.0, INV_SQRT2),   // x+z, step 3
    vec3(INV_SQRT2, INV_SQRT2, 0.0));  // x+y, step 4

float sdConstruction(vec3 p) {
    // Latest joined acts first: x+y, then x+z, then y+z, then the scale.
    for (int plane = 2; plane >= 0; plane--) {
        if (u_step >= plane + 2) {
            float h = dot(p, FOLD_NORMAL[plane]) - u_offset[plane];
            if (h < 0.0) p -= 2.0 * h * FOLD_NORMAL[plane];
        }
    }
    p = u_scale * p - vec3(u_scale - 1.0);
    float scale;
    vec3 q = foldSierpinski(p, u_levels, scale);
    int face;
    return sdTetra(q, face) * scale / u_scale;
}
