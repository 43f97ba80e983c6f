// Distance estimator of the lit scene: the GLSL twin of scenes/lit_de.py (same
// operations in the same order). renderers/march_lit.py defines the level and
// shape (N_LEVEL, SHAPE), the grid (LIT_SIDE tiles a side, LIT_SPACING apart,
// each tetrahedron within LIT_BOX_HALF of its tile's offset) and the ground
// square (height LIT_GROUND_Y, half side LIT_GROUND_HALF).

#include "sierpinski.glsl"

// Cell of p along x and z, clamped so only the grid's tiles exist; local: p
// moved into that tile. floor(v + 0.5), as the numpy twin rounds.
vec2 tileCell(real3 p, out real3 local) {
    real half_ = real(LIT_SIDE - 1) * real(0.5);
    vec2 cell = vec2(clamp(floor(p.x / real(LIT_SPACING) + half_ + real(0.5)), real(0), real(LIT_SIDE - 1)),
                     clamp(floor(p.z / real(LIT_SPACING) + half_ + real(0.5)), real(0), real(LIT_SIDE - 1)));
    local = p - real3((real(cell.x) - half_) * real(LIT_SPACING), real(0), (real(cell.y) - half_) * real(LIT_SPACING));
    return cell;
}

// Lower bound of the distance to every other tile's tetrahedron: the gap to
// the adjacent neighbour's bounding box along x or z, on sides that have one.
real neighbourGap(vec2 cell, real3 local) {
    real reach = real(LIT_SPACING) - real(LIT_BOX_HALF), gap = real(1.0 / 0.0);
    if (cell.x > 0.0) gap = min(gap, reach + local.x);
    if (cell.x < float(LIT_SIDE - 1)) gap = min(gap, reach - local.x);
    if (cell.y > 0.0) gap = min(gap, reach + local.z);
    if (cell.y < float(LIT_SIDE - 1)) gap = min(gap, reach - local.z);
    return gap;
}

// DE of the repeated tetrahedra; local: p in its own tile (for normals and traps).
real tetraDE(real3 p, out real3 local) {
#if LIT_SIDE > 1
    vec2 cell = tileCell(p, local);
    return min(sdSierpinski(local, N_LEVEL, SHAPE), neighbourGap(cell, local));
#else
    local = p;
    return sdSierpinski(p, N_LEVEL, SHAPE);
#endif
}

// Exact distance to the ground square.
real groundDE(real3 p) {
    real dx = max(abs(p.x) - real(LIT_GROUND_HALF), real(0));
    real dz = max(abs(p.z) - real(LIT_GROUND_HALF), real(0));
    real dy = p.y - real(LIT_GROUND_Y);
    return sqrt(dx * dx + dy * dy + dz * dz);
}

// DE of the whole scene; onGround: the ground is nearer than every tetrahedron.
real sceneDE(real3 p, out bool onGround, out real tetra, out real3 local) {
    tetra = tetraDE(p, local);
    real ground = groundDE(p);
    onGround = ground < tetra;
    return min(tetra, ground);
}

// Orbit-trap albedo of a tetrahedron point in its own tile (twin of scenes.lighting.trap_albedo), in place of
// ALBEDO; TRAP_BASE and TRAP_SPAN come with the lighting's constants.
real3 trapAlbedo(real3 local) {
    return TRAP_BASE + TRAP_SPAN * clamp(orbitTrapSierpinski(local, N_LEVEL), real3(0), real3(1));
}
