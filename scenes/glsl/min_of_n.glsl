// The Sierpinski tetrahedron's DE built as "the minimum of a million distance
// estimators" (seed 000): each level-n tetrahedron's own plane bound, smallest
// over all 4^n of them. The GLSL twin of scenes/de.py's nearest_tetrahedron
// (same sums in the same order). It comes after sierpinski.glsl (INV_SQRT3,
// the P_ macros) and needs N_LEVEL and N_TETRAHEDRA (4^N_LEVEL) defined: a
// fixed trip count, as the fold has. Its cost is the point: 4^n tetrahedra a
// DE call where the fold takes n folds.
//
// Every level-n tetrahedron is the level-0 one scaled by 2^-n about its centre,
// so the buffer holds centres only (x, y, z and a pad: std430's vec4 stride),
// from scenes/de.py's tetrahedron_centres (exact in float up to level 22).

#include "sierpinski.glsl"

layout(std430, binding = 4) readonly buffer Tetrahedra { float tetra_centre[]; };

// Largest of a tetrahedron's four face sums at q = p - centre (sdTetraP's order).
realP tetraSumsP(realP qx, realP qy, realP qz) {
    realP best = -qx - qy - qz;
    best = max(best, -qx + qy + qz);
    best = max(best, qx - qy + qz);
    best = max(best, qx + qy - qz);
    return best;
}

// Tetrahedron i's centre, in real.
real3 tetraCentre(int i) {
    return real3(tetra_centre[4 * i], tetra_centre[4 * i + 1], tetra_centre[4 * i + 2]);
}

// The min-of-N DE of each point of the packet. The offset 2^-n and 1/sqrt(3)
// are alike for every tetrahedron, so they are applied once, after the minimum.
realP sdMinOfNP(realP x, realP y, realP z) {
    real3 c = tetraCentre(0);
    realP best = tetraSumsP(x - c.x, y - c.y, z - c.z);
    for (int i = 1; i < N_TETRAHEDRA; i++) {
        c = tetraCentre(i);
        best = min(best, tetraSumsP(x - c.x, y - c.y, z - c.z));
    }
    return (best - ldexp(real(1), -N_LEVEL)) * INV_SQRT3;
}

// Outward normal of each point's nearest tetrahedron (first smallest bound),
// at its face of largest sum (first largest, as sdTetra chooses): one more
// pass over the tetrahedra per packet.
void nMinOfNP(realP x, realP y, realP z, out realP nx, out realP ny, out realP nz) {
    realP least = realP(0);
    nx = realP(0); ny = realP(0); nz = realP(0);
    for (int i = 0; i < N_TETRAHEDRA; i++) {
        real3 c = tetraCentre(i);
        realP qx = x - c.x, qy = y - c.y, qz = z - c.z;
        realP lx, ly, lz;
        realP best = largestFaceP(qx, qy, qz, lx, ly, lz);
        boolP nearer = i == 0 ? boolP(true) : P_LT(best, least);
        least = mix(least, best, nearer);
        nx = mix(nx, lx, nearer); ny = mix(ny, ly, nearer); nz = mix(nz, lz, nearer);
    }
}
