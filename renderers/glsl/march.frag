// Sphere tracing of the folding DE, as an llvmpipe compute shader: one ray per
// pixel centre, the camera convention of scenes/camera.py, in `real` precision.
// renderers/march.py compiles it per MODE with the level, shape and packet
// size as constants (N_LEVEL, SHAPE, PACKET; realP/boolP/intP the packet's
// types), so the fold loop has a fixed trip count.
//
// Each invocation marches a packet of PACKET neighbouring rays in lock step:
// llvmpipe runs 8 invocations as one SIMD vector and each fold waits for the
// one before, so the packet's independent rays keep the CPU busy.
//
// MODE_FIRST: every ray, in packets of neighbours (2x2 for 4), from where it
//   enters its bound (rays that miss it take no step).
// MODE_LIST: the rays MODE_FIRST (or the last MODE_LIST) left marching,
//   PACKET consecutive list entries per invocation.
// A march spans several of these stages only when it needs more steps than
// one can take: llvmpipe stops every loop of an invocation once all its loops
// together have run 65535 times, which would cut the fold loop short and turn
// the DE wrong, so march.py keeps u_cap below that. A stage lists the rays
// still marching at its end with their whole state, so stages change nothing
// in a ray's march. A ray still MARCHING after u_max_steps is UNRESOLVED.
//
// Two variants, compiled in by march.py's defines, the default shader being
// neither (both 0):
// STEPPING_FIXED: the fixed-step march the seeds set sphere tracing against:
//   every step advances u_fixed_step, whatever the DE says (see marchStep).
// DE_MIN_OF_N: the DE as the minimum of the 4^n tetrahedra's own plane bounds
//   (scenes/glsl/min_of_n.glsl), its normals from the nearest tetrahedron.
//
// Results go to one buffer of three planes (march.py reads them as arrays):
// depth (float t of a hit, +inf otherwise), steps (int bits) and the pixel's
// colour as RGBA8 (scenes/glsl/shade.glsl's rule, the twin of scenes.shade)
// whose alpha is its code: the status, plus 4 x the face of a hit (its normal
// FACE_NORMALS[face], which the host looks up).

#include "sierpinski.glsl"
#include "shade.glsl"
#if DE_MIN_OF_N
#include "min_of_n.glsl"
#endif

#define MODE_FIRST 0
#define MODE_LIST 1

uniform real3 u_eye;
uniform real3 u_forward;
uniform real3 u_right;
uniform real3 u_up;
uniform real u_tan_half_fov;
uniform ivec2 u_size;
uniform int u_max_steps;     // over all stages
uniform int u_cap;           // steps of this stage
uniform uint u_count;        // MODE_LIST: entries in the list
uniform real u_eps;          // hit when DE < u_eps * t: a fraction of the pixel footprint
uniform real u_step_factor;  // < 1 is safer, > 1 overshoots
uniform real u_relax;        // over-relaxation factor (1: plain steps)
uniform real u_max_dist;     // <= 0: stop where the ray leaves the bound
uniform real u_radius;       // circumsphere of the object
#if STEPPING_FIXED
uniform real u_fixed_step;   // world units a step, whatever the DE
#endif

layout(std430, binding = 0) buffer Result { float result[]; };
layout(std430, binding = 1) readonly buffer ListIn { float list_in[]; };
layout(std430, binding = 2) writeonly buffer ListOut { float list_out[]; };
layout(std430, binding = 3) buffer Count { uint list_count; };
const int PLANE_DEPTH = 0, PLANE_STEPS = 1, PLANE_COLOUR = 2;
const int ENTRY = 12;  // floats per list entry: see saveRay

layout(local_size_x = 64) in;

const float MISS = 0.0, HIT = 1.0, UNRESOLVED = 2.0, MARCHING = 3.0, EMPTY = 4.0;
const float INF = 1.0 / 0.0;

int planeIndex(int plane, int pixel) { return plane * u_size.x * u_size.y + pixel; }

// The unit rays through the pixel centres of a packet (column px, row py per
// component; rows from the top): normalize(u_forward + x u_right + y u_up),
// component by component, with the operations llvmpipe uses for normalize and
// dot (x * x + (y * y + z * z), inversesqrt), so results match the scalar ones.
void rayDirectionP(realP px, realP py, out realP dx, out realP dy, out realP dz) {
    real aspect = real(u_size.x) / real(u_size.y);
    realP x = ((px + real(0.5)) / real(u_size.x) * real(2) - real(1)) * u_tan_half_fov * aspect;
    realP y = (real(1) - (py + real(0.5)) / real(u_size.y) * real(2)) * u_tan_half_fov;
    dx = u_forward.x + x * u_right.x + y * u_up.x;
    dy = u_forward.y + x * u_right.y + y * u_up.y;
    dz = u_forward.z + x * u_right.z + y * u_up.z;
    realP scale = inversesqrt(dx * dx + (dy * dy + dz * dz));
    dx *= scale; dy *= scale; dz *= scale;
}

// The stretches [t0, t1] of a packet's rays that can hold a hit (false where
// none), without branches: one SIMD vector, all lanes alike. The circumsphere,
// clipped (BOUND_TETRA) to the level-0 tetrahedron with its faces pushed out
// by twice the largest hit threshold and float rounding of the eye: the DE
// never falls below the level-0 plane bound (each level's set holds the next
// one's), so no point outside can be a hit.
boolP rayBoundsP(realP dx, realP dy, realP dz, out realP t0, out realP t1) {
    realP b = u_eye.x * dx + (u_eye.y * dy + u_eye.z * dz);  // dot's order
    realP h = b * b - (dot(u_eye, u_eye) - u_radius * u_radius);
    t1 = -b + sqrt(max(h, realP(0)));
    t0 = max(realP(0), -b - sqrt(max(h, realP(0))));
    boolP inside = P_AND(P_GE(h, realP(0)), P_GE(t1, realP(0)));
#if BOUND_TETRA
    realP margin = real(2) * u_eps * t1 + real(1e-6) * (length(u_eye) + u_radius);
    realP limit = real(1) + margin / INV_SQRT3;
    for (int k = 0; k < 4; k++) {  // s . p <= limit on face k
        real3 s = -TETRA_CORNER[k];
        realP along = s.x * dx + (s.y * dy + s.z * dz), room = limit - dot(s, u_eye);
        realP cut = room / along;  // unused where along is 0
        t1 = mix(t1, min(t1, cut), P_GT(along, realP(0)));
        t0 = mix(t0, max(t0, cut), P_LT(along, realP(0)));
        inside = P_AND(inside, P_NOT(P_AND(P_EQ(along, realP(0)), P_LT(room, realP(0)))));
    }
    inside = P_AND(inside, P_LE(t0, t1));
#endif
    if (u_max_dist > real(0)) t1 = min(t1, realP(u_max_dist));
    return P_AND(inside, P_GE(t1, realP(0)));
}

// The rays of one packet: direction, stretch, progress and relaxation state.
struct March {
    realP dx, dy, dz, t, t_end, status, steps;
    realP omega, t_prev, d_prev, step_prev;  // over-relaxation, see marchStep
    boolP relaxed;                           // the last step went beyond the DE and is not yet checked
};

// Aim the packet's rays through their pixels (column px, row py per
// component) and start each at its bound: MARCHING, or MISS where it has none.
void aimPacket(inout March m, realP px, realP py) {
    rayDirectionP(px, py, m.dx, m.dy, m.dz);
    realP t0;
    boolP inside = rayBoundsP(m.dx, m.dy, m.dz, t0, m.t_end);
    m.t = t0; m.t_prev = t0; m.steps = realP(0); m.omega = realP(u_relax);
    m.d_prev = realP(0); m.step_prev = realP(0); m.relaxed = boolP(false);
    m.status = mix(realP(MISS), realP(MARCHING), inside);
}

// The scene's DE and exact normals at each point of the packet: the fold, or
// (DE_MIN_OF_N) the minimum over the level-n tetrahedra.
realP sceneDEP(realP x, realP y, realP z) {
#if DE_MIN_OF_N
    return sdMinOfNP(x, y, z);
#else
    return sdSierpinskiP(x, y, z, N_LEVEL, SHAPE);
#endif
}

void sceneNormalP(realP x, realP y, realP z, out realP nx, out realP ny, out realP nz) {
#if DE_MIN_OF_N
    nMinOfNP(x, y, z, nx, ny, nz);
#else
    nSierpinskiP(x, y, z, N_LEVEL, nx, ny, nz);
#endif
}

#if STEPPING_FIXED
// One fixed step of every ray of the packet still MARCHING, as seed 001's
// "step-amount" rays walk: the DE is read only to ask "are we in (or within
// the hit threshold of) the object yet?", never to size the step. A hit is
// the first sample that is, at that sample's t, unrefined: the seeds' march
// stops where it finds itself inside, so its depth overshoots the surface by
// up to one step and a part thinner than a step can be stepped over. No
// relaxation state: t and steps are all a ray carries.
void marchStep(inout March m) {
    boolP going = P_EQ(m.status, realP(MARCHING));
    realP d = sceneDEP(u_eye.x + m.t * m.dx, u_eye.y + m.t * m.dy, u_eye.z + m.t * m.dz);
    m.steps = mix(m.steps, m.steps + real(1), going);
    realP t_next = m.t + realP(u_fixed_step);
    // The later rule wins, as in sphere tracing's step.
    realP now = mix(realP(MARCHING), realP(UNRESOLVED), P_LE(t_next, m.t));
    now = mix(now, realP(MISS), P_GT(t_next, m.t_end));
    now = mix(now, realP(HIT), P_LT(d, u_eps * m.t));
    m.status = mix(m.status, now, going);
    m.t = mix(m.t, t_next, P_AND(going, P_EQ(m.status, realP(MARCHING))));
    boolP spent = P_AND(P_EQ(m.status, realP(MARCHING)), P_GE(m.steps, realP(u_max_steps)));
    m.status = mix(m.status, realP(UNRESOLVED), spent);
}
#else
// One step of every ray of the packet still MARCHING.
//
// Over-relaxation (Keinert et al. 2014): a step is u_relax times the DE; it
// was safe if the unbounding spheres at its two ends overlap, else the ray
// goes back to the plain step from its last accepted point and stops relaxing.
// Hits, misses and lost steps are judged at accepted points only, misses and
// lost steps on the plain step, so relaxing never passes a surface.
void marchStep(inout March m) {
    boolP going = P_EQ(m.status, realP(MARCHING));
    realP d = sceneDEP(u_eye.x + m.t * m.dx, u_eye.y + m.t * m.dy, u_eye.z + m.t * m.dz);
    m.steps = mix(m.steps, m.steps + real(1), going);
    boolP fail = P_AND(P_AND(going, m.relaxed), P_LT(d + m.d_prev, m.step_prev));
    m.t = mix(m.t, m.t_prev + m.d_prev, fail);
    m.omega = mix(m.omega, realP(1), fail);
    m.relaxed = P_AND(m.relaxed, P_NOT(fail));
    boolP judged = P_AND(going, P_NOT(fail));
    realP t_plain = m.t + d * u_step_factor;
    // The later rule wins: a hit, else a miss, else a step lost in t's rounding.
    realP now = mix(realP(MARCHING), realP(UNRESOLVED), P_LE(t_plain, m.t));
    now = mix(now, realP(MISS), P_GT(t_plain, m.t_end));
    now = mix(now, realP(HIT), P_LT(d, u_eps * m.t));
    m.status = mix(m.status, now, judged);
    boolP on = P_AND(judged, P_EQ(m.status, realP(MARCHING)));
    m.t_prev = mix(m.t_prev, m.t, on);
    m.d_prev = mix(m.d_prev, d, on);
    m.step_prev = mix(m.step_prev, d * m.omega, on);
    m.relaxed = mix(m.relaxed, P_GT(m.omega, realP(1)), on);
    m.t = mix(m.t, m.t + d * m.omega * u_step_factor, on);
    // Out of steps (a failed relaxed step counts: it was a DE evaluation).
    boolP spent = P_AND(P_EQ(m.status, realP(MARCHING)), P_GE(m.steps, realP(u_max_steps)));
    m.status = mix(m.status, realP(UNRESOLVED), spent);
}
#endif

// Which face a hit's normal is: FACE_NORMALS[k] (= -TETRA_CORNER[k] / sqrt 3)
// has x > 0 for k = 2, 3 and y > 0 for k = 1, 3.
uint faceOf(vec3 normal) { return (normal.x > 0.0 ? 2u : 0u) + (normal.y > 0.0 ? 1u : 0u); }

// A pixel's three planes: depth, steps, and its colour with its code.
void storeResult(int pixel, float status, real t, float steps, vec3 normal) {
    result[planeIndex(PLANE_DEPTH, pixel)] = status == HIT ? float(t) : INF;
    result[planeIndex(PLANE_STEPS, pixel)] = intBitsToFloat(int(steps));
    uint code = uint(status) + (status == HIT ? 4u * faceOf(normal) : 0u);
    uvec3 rgb = pixelColour(int(status), lambertRadiance(dvec3(normal)));
    result[planeIndex(PLANE_COLOUR, pixel)] = uintBitsToFloat(packRGBA8(rgb, code));
}

// A real as two floats (hi + lo: exact for float, to ~48 bits for double).
void putReal(int at, real v) { float hi = float(v); list_out[at] = hi; list_out[at + 1] = float(v - real(hi)); }
real getReal(int at) { return real(list_in[at]) + real(list_in[at + 1]); }

// Ray k, still marching, to list entry e: its pixel (column, row) and its state.
void saveRay(March m, int k, uint e, int pixel) {
    int at = int(e) * ENTRY;
    list_out[at] = float(pixel % u_size.x);
    list_out[at + 1] = float(pixel / u_size.x);
    putReal(at + 2, P_LANE(m.t, k));
    list_out[at + 4] = float(P_LANE(m.steps, k));
    putReal(at + 5, P_LANE(m.t_prev, k));
    putReal(at + 7, P_LANE(m.d_prev, k));
    putReal(at + 9, P_LANE(m.step_prev, k));
    list_out[at + 11] = float(int(P_LANE(m.relaxed, k)) + 2 * int(P_LANE(m.omega, k) == real(1)));
}

// Ray k's state from list entry e (aimPacket has made its direction and stretch again).
void loadRay(inout March m, int k, uint e) {
    int at = int(e) * ENTRY;
    P_LANE(m.t, k) = getReal(at + 2);
    P_LANE(m.steps, k) = real(list_in[at + 4]);
    P_LANE(m.t_prev, k) = getReal(at + 5);
    P_LANE(m.d_prev, k) = getReal(at + 7);
    P_LANE(m.step_prev, k) = getReal(at + 9);
    int flags = int(list_in[at + 11]);
    P_LANE(m.relaxed, k) = (flags & 1) != 0;
    if ((flags & 2) != 0) P_LANE(m.omega, k) = real(1);
    P_LANE(m.status, k) = MARCHING;
}

// Append the packet's rays still MARCHING to the output list.
void listRays(March m, intP pixels) {
    uint going = 0u;
    for (int k = 0; k < PACKET; k++) going += uint(P_LANE(m.status, k) == MARCHING);
    if (going == 0u) return;
    uint e = atomicAdd(list_count, going);  // one atomic per invocation, not per ray
    for (int k = 0; k < PACKET; k++) {
        if (P_LANE(m.status, k) == MARCHING) saveRay(m, k, e++, P_LANE(pixels, k));
    }
}

// March the packet for this stage; store the rays that ended, list the others.
void marchStage(inout March m, intP pixels) {
    for (int i = 0; i < u_cap; i++) {
        if (!P_ANY(P_EQ(m.status, realP(MARCHING)))) break;
        marchStep(m);
    }
    // Exact outward normals of the hits, by undoing the folds at the hit point
    // (or from the nearest tetrahedron): one more DE-sized evaluation, for the
    // whole packet at once.
    realP nx = realP(0), ny = realP(0), nz = realP(0);
    boolP hit = P_EQ(m.status, realP(HIT));
    if (P_ANY(hit)) sceneNormalP(u_eye.x + m.t * m.dx, u_eye.y + m.t * m.dy, u_eye.z + m.t * m.dz, nx, ny, nz);
    for (int k = 0; k < PACKET; k++) {
        float s = float(P_LANE(m.status, k));
        vec3 normal = s == HIT ? vec3(P_LANE(nx, k), P_LANE(ny, k), P_LANE(nz, k)) : vec3(0.0);
        // A ray that missed its bound took no step: the planes hold its miss already (march.py writes them first).
        if (s != MARCHING && s != EMPTY && !(s == MISS && P_LANE(m.steps, k) == real(0))) storeResult(P_LANE(pixels, k), s, P_LANE(m.t, k), float(P_LANE(m.steps, k)), normal);
    }
    listRays(m, pixels);
}

#if MODE == MODE_FIRST
const ivec2 PACKET_SHAPE = ivec2(PACKET_W, PACKET_H);  // a packet's rays: side by side, then stacked

// Each work group is 8x8 packets, each SIMD vector of 8 lanes a 4x2 block of
// them: a vector's rays are neighbours, with alike marches.
ivec2 packetBase() {
    uint i = gl_LocalInvocationIndex;
    uvec2 lane = uvec2(i % 4u, (i / 4u) % 2u), vector = uvec2((i / 8u) % 2u, i / 16u);
    return PACKET_SHAPE * ivec2(gl_WorkGroupID.xy * 8u + lane + uvec2(4u, 2u) * vector);
}

void main() {
    ivec2 base = packetBase();
    realP px, py;
    intP pixels;
    for (int k = 0; k < PACKET; k++) {
        ivec2 pixel = base + ivec2(k % PACKET_W, k / PACKET_W);
        P_LANE(px, k) = real(pixel.x); P_LANE(py, k) = real(pixel.y);
        P_LANE(pixels, k) = pixel.y * u_size.x + pixel.x;
    }
    March m;
    aimPacket(m, px, py);
    for (int k = 0; k < PACKET; k++) {
        if (P_LANE(px, k) >= real(u_size.x) || P_LANE(py, k) >= real(u_size.y)) P_LANE(m.status, k) = EMPTY;  // a packet at the image's edge
    }
    if (!P_ANY(P_EQ(m.status, realP(MARCHING)))) return;
    marchStage(m, pixels);
}

#elif MODE == MODE_LIST
void main() {
    uint first = gl_GlobalInvocationID.x * uint(PACKET);
    if (first >= u_count) return;
    realP px = realP(0), py = realP(0);
    intP pixels = intP(0);
    for (int k = 0; k < PACKET; k++) {
        int at = int(min(first + uint(k), u_count - 1u)) * ENTRY;
        P_LANE(px, k) = real(list_in[at]); P_LANE(py, k) = real(list_in[at + 1]);
        P_LANE(pixels, k) = int(P_LANE(py, k)) * u_size.x + int(P_LANE(px, k));
    }
    March m;
    aimPacket(m, px, py);
    for (int k = 0; k < PACKET; k++) {
        if (first + uint(k) < u_count) loadRay(m, k, first + uint(k));
        else P_LANE(m.status, k) = EMPTY;
    }
    marchStage(m, pixels);
}

#endif
