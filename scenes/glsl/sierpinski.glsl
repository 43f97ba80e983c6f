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

#ifdef PACKET
// Packets: PACKET independent points at once, one per component of realP
// (the loader defines PACKET as 1, 2 or 4, realP as real or its 2-/4-vector
// and boolP, floatP, intP likewise). llvmpipe runs a shader on one SIMD vector of pixels
// at a time and each fold waits for the one before, so one ray's DE is a
// chain of dependent instructions; the components of a packet are
// independent chains the CPU overlaps. Same operations in the same order as
// foldSierpinski and sdTetra, so each component equals sdSierpinski's result.
#if PACKET == 1
#define P_LT(a, b) ((a) < (b))
#define P_GT(a, b) ((a) > (b))
#define P_LE(a, b) ((a) <= (b))
#define P_GE(a, b) ((a) >= (b))
#define P_EQ(a, b) ((a) == (b))
#define P_ANY(b) (b)
#define P_NOT(b) (!(b))
#define P_LANE(v, k) (v)
#else
#define P_LT(a, b) lessThan(a, b)
#define P_GT(a, b) greaterThan(a, b)
#define P_LE(a, b) lessThanEqual(a, b)
#define P_GE(a, b) greaterThanEqual(a, b)
#define P_EQ(a, b) equal(a, b)
#define P_ANY(b) any(b)
#define P_NOT(b) not(b)
#define P_LANE(v, k) (v)[k]
#endif
// Componentwise and / or of boolP values (GLSL has && and || for bool only).
#define P_AND(a, b) mix(boolP(false), b, a)
#define P_OR(a, b) mix(b, boolP(true), a)

// One fold and scale of each point of the packet (x, y, z: one point per component).
void foldOnceP(inout realP x, inout realP y, inout realP z) {
    boolP c = P_LT(x + y, realP(0));
    realP a = mix(x, -y, c), b = mix(y, -x, c);
    x = a; y = b;
    c = P_LT(x + z, realP(0));
    a = mix(x, -z, c); b = mix(z, -x, c);
    x = a; z = b;
    c = P_LT(y + z, realP(0));
    a = mix(y, -z, c); b = mix(z, -y, c);
    y = a; z = b;
    x = real(2) * x - real(1); y = real(2) * y - real(1); z = real(2) * z - real(1);
}

// foldSierpinski of each point of the packet.
void foldSierpinskiP(inout realP x, inout realP y, inout realP z, int n) {
    for (int i = 0; i < n; i++) foldOnceP(x, y, z);
}

// sdTetra's plane bound of each folded point of the packet (same comparisons).
realP sdTetraP(realP x, realP y, realP z) {
    realP best = -x - y - z;
    best = max(best, -x + y + z);
    best = max(best, x - y + z);
    best = max(best, x + y - z);
    return (best - real(1)) * INV_SQRT3;
}

// sdSierpinski of each point of the packet.
realP sdSierpinskiP(realP x, realP y, realP z, int n, int shape) {
    foldSierpinskiP(x, y, z, n);
    real scale = ldexp(real(1), -n);  // 2^-n exactly, as foldSierpinski's
    if (shape == SHAPE_EXACT) {
        realP d;
        for (int k = 0; k < PACKET; k++) P_LANE(d, k) = sdTetraExact(real3(P_LANE(x, k), P_LANE(y, k), P_LANE(z, k)));
        return d * scale;
    }
    return sdTetraP(x, y, z) * scale;
}
#endif

#ifdef PACKET
// The largest face-plane sum of each point about the level-0 tetrahedron (the
// first largest, as sdTetra chooses its face) and that face's outward normal
// l = -TETRA_CORNER[face] / sqrt(3).
realP largestFaceP(realP x, realP y, realP z, out realP lx, out realP ly, out realP lz) {
    realP best = -x - y - z;
    lx = realP(-INV_SQRT3); ly = realP(-INV_SQRT3); lz = realP(-INV_SQRT3);
    realP d = -x + y + z;
    boolP take = P_GT(d, best);
    best = mix(best, d, take);
    lx = mix(lx, realP(-INV_SQRT3), take); ly = mix(ly, realP(INV_SQRT3), take); lz = mix(lz, realP(INV_SQRT3), take);
    d = x - y + z;
    take = P_GT(d, best);
    best = mix(best, d, take);
    lx = mix(lx, realP(INV_SQRT3), take); ly = mix(ly, realP(-INV_SQRT3), take); lz = mix(lz, realP(INV_SQRT3), take);
    d = x + y - z;
    take = P_GT(d, best);
    lx = mix(lx, realP(INV_SQRT3), take); ly = mix(ly, realP(INV_SQRT3), take); lz = mix(lz, realP(-INV_SQRT3), take);
    return mix(best, d, take);
}

// nSierpinski of each point of the packet (x, y, z: one point per component):
// the folds' reflections tracked on the basis vectors c0, c1, c2, the face
// chosen as sdTetra chooses it, and the same dot products, so each component
// equals nSierpinski's result.
void nSierpinskiP(realP x, realP y, realP z, int n, out realP nx, out realP ny, out realP nz) {
    realP c0x = realP(1), c0y = realP(0), c0z = realP(0);
    realP c1x = realP(0), c1y = realP(1), c1z = realP(0);
    realP c2x = realP(0), c2y = realP(0), c2z = realP(1);
    for (int i = 0; i < n; i++) {
        boolP f = P_LT(x + y, realP(0));
        realP a = mix(x, -y, f); y = mix(y, -x, f); x = a;
        a = mix(c0x, -c0y, f); c0y = mix(c0y, -c0x, f); c0x = a;
        a = mix(c1x, -c1y, f); c1y = mix(c1y, -c1x, f); c1x = a;
        a = mix(c2x, -c2y, f); c2y = mix(c2y, -c2x, f); c2x = a;
        f = P_LT(x + z, realP(0));
        a = mix(x, -z, f); z = mix(z, -x, f); x = a;
        a = mix(c0x, -c0z, f); c0z = mix(c0z, -c0x, f); c0x = a;
        a = mix(c1x, -c1z, f); c1z = mix(c1z, -c1x, f); c1x = a;
        a = mix(c2x, -c2z, f); c2z = mix(c2z, -c2x, f); c2x = a;
        f = P_LT(y + z, realP(0));
        a = mix(y, -z, f); z = mix(z, -y, f); y = a;
        a = mix(c0y, -c0z, f); c0z = mix(c0z, -c0y, f); c0y = a;
        a = mix(c1y, -c1z, f); c1z = mix(c1z, -c1y, f); c1y = a;
        a = mix(c2y, -c2z, f); c2z = mix(c2z, -c2y, f); c2y = a;
        x = real(2) * x - real(1); y = real(2) * y - real(1); z = real(2) * z - real(1);
    }
    realP lx, ly, lz;
    largestFaceP(x, y, z, lx, ly, lz);
    nx = c0x * lx + (c0y * ly + c0z * lz);  // dot's order
    ny = c1x * lx + (c1y * ly + c1z * lz);
    nz = c2x * lx + (c2y * ly + c2z * lz);
}
#endif

// Orbit trap: the componentwise smallest |coordinate| of p and of its images
// after each fold and scaling (foldSierpinski's operations, in its order):
// the twin of scenes.de.orbit_trap. Near the solid it lies in [0, 1].
real3 orbitTrapSierpinski(real3 p, int n) {
    real3 trap = abs(p);
    for (int i = 0; i < n; i++) {
        if (p.x + p.y < real(0)) p.xy = -p.yx;
        if (p.x + p.z < real(0)) p.xz = -p.zx;
        if (p.y + p.z < real(0)) p.yz = -p.zy;
        p = real(2) * p - real3(1);
        trap = min(trap, abs(p));
    }
    return trap;
}
