// Sierpinski tetrahedron as a folding distance estimator: the GLSL twin of
// scenes/de.py (same operations in the same order; tests prove they agree).
// The loader defines `real` and `real3` as float/vec3 or double/dvec3.

#define SHAPE_PLANES 0
#define SHAPE_EXACT 1

// Outward face normals of the level-0 tetrahedron times sqrt(3): face k is
// opposite corner k and its normal is -corner_k.
const real3 TETRA_CORNER[4] = real3[4](
    real3(1, 1, 1), real3(1, -1, -1), real3(-1, 1, -1), real3(-1, -1, 1));
// Spelled as an expression: an unsuffixed literal would be single precision.
const real INV_SQRT3 = real(1) / sqrt(real(3));

// Largest signed plane distance: exact inside, a lower bound outside.
real sdTetra(real3 p, out int face) {
    real best = -p.x - p.y - p.z;
    face = 0;
    real d = -p.x + p.y + p.z; if (d > best) { best = d; face = 1; }
    d = p.x - p.y + p.z;       if (d > best) { best = d; face = 2; }
    d = p.x + p.y - p.z;       if (d > best) { best = d; face = 3; }
    return (best - real(1)) * INV_SQRT3;
}

real sdSegment(real3 p, real3 a, real3 b) {
    real3 pa = p - a, ba = b - a;
    real h = clamp(dot(pa, ba) / dot(ba, ba), real(0), real(1));
    return length(pa - ba * h);
}

// Exact distance to the level-0 tetrahedron: the plane bound wherever the
// nearest point lies inside a face, else the distance to the nearest edge.
real sdTetraExact(real3 p) {
    int face;
    real d = sdTetra(p, face);
    if (d <= real(0)) return d;
    real3 q = p + TETRA_CORNER[face] * (d * INV_SQRT3);  // projection onto that face
    bool insideFace = true;
    for (int k = 0; k < 4; k++) {
        if (k != face && -dot(q, TETRA_CORNER[k]) - real(1) > real(0)) insideFace = false;
    }
    if (insideFace) return d;
    real e = sdSegment(p, TETRA_CORNER[0], TETRA_CORNER[1]);
    e = min(e, sdSegment(p, TETRA_CORNER[0], TETRA_CORNER[2]));
    e = min(e, sdSegment(p, TETRA_CORNER[0], TETRA_CORNER[3]));
    e = min(e, sdSegment(p, TETRA_CORNER[1], TETRA_CORNER[2]));
    e = min(e, sdSegment(p, TETRA_CORNER[1], TETRA_CORNER[3]));
    e = min(e, sdSegment(p, TETRA_CORNER[2], TETRA_CORNER[3]));
    return e;
}

// Fold by the planes x+y=0, x+z=0, y+z=0 to the side where the sum is >= 0,
// then scale by 2 about (1,1,1); n times. Returns the folded point and the
// factor 2^-n that turns its distance back into world units.
real3 foldSierpinski(real3 p, int n, out real scale) {
    scale = real(1);
    for (int i = 0; i < n; i++) {
        if (p.x + p.y < real(0)) p.xy = -p.yx;
        if (p.x + p.z < real(0)) p.xz = -p.zx;
        if (p.y + p.z < real(0)) p.yz = -p.zy;
        p = real(2) * p - real3(1);
        scale *= real(0.5);
    }
    return p;
}

real sdSierpinski(real3 p, int n, int shape) {
    real scale;
    real3 q = foldSierpinski(p, n, scale);
    int face;
    real d = (shape == SHAPE_EXACT) ? sdTetraExact(q) : sdTetra(q, face);
    return d * scale;
}

// Exact outward normal of the face nearest p: the folded tetrahedron's face
// normal carried back through the same reflections (scaling keeps directions).
real3 nSierpinski(real3 p, int n) {
    real3 c0 = real3(1, 0, 0), c1 = real3(0, 1, 0), c2 = real3(0, 0, 1);
    for (int i = 0; i < n; i++) {
        if (p.x + p.y < real(0)) { p.xy = -p.yx; c0.xy = -c0.yx; c1.xy = -c1.yx; c2.xy = -c2.yx; }
        if (p.x + p.z < real(0)) { p.xz = -p.zx; c0.xz = -c0.zx; c1.xz = -c1.zx; c2.xz = -c2.zx; }
        if (p.y + p.z < real(0)) { p.yz = -p.zy; c0.yz = -c0.zy; c1.yz = -c1.zy; c2.yz = -c2.zy; }
        p = real(2) * p - real3(1);
    }
    int face;
    sdTetra(p, face);
    real3 local = -TETRA_CORNER[face] * INV_SQRT3;
    return real3(dot(c0, local), dot(c1, local), dot(c2, local));
}
