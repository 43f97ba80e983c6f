// The lit scene (scenes/effects.py) sphere traced, one ray per invocation, in
// float32: renderers/march_lit.py prepends the constants (scenes.lighting's
// and its own #defines), the DE (scenes/glsl/sierpinski.glsl) and the scene's
// DE (lit_scene.glsl). Each pixel marches its primary ray, then shades what it
// hit: shadow marches toward each light (SHADOWS 1 hard, 2 soft for light 0),
// ambient occlusion (AO_METHOD 1 from the primary steps, 2 five samples along
// the normal), orbit-trap albedo (ORBIT_TRAP), and mirror marches from
// tetrahedron hits up to REFLECTIONS deep, refracted marches through up to
// REFRACTION interfaces of the dielectric tetrahedron (inside it on -DE), and
// with DOF the colour from DOF_SAMPLES thin-lens rays. One dispatch, no stages: llvmpipe
// ends every loop of an invocation once all its loops have run 65535 times in
// total, so march_lit.check_scene refuses settings whose worst case could
// reach that, and a march that uses up its steps is UNRESOLVED, never cut short.
//
// Results are planes of one float buffer (march_lit.PLANES names them).

#include "sierpinski.glsl"
#include "lighting.glsl"
#include "lit_scene.glsl"
#include "box.glsl"

layout(local_size_x = 8, local_size_y = 8) in;

uniform vec3 u_eye;
uniform vec3 u_forward;
uniform vec3 u_right;
uniform vec3 u_up;
uniform float u_tan_half_fov;
uniform ivec2 u_size;
uniform int u_max_steps;     // per march (primary, shadow and mirror alike)
uniform float u_eps;         // hit when DE < u_eps * path length: a fraction of the pixel footprint
uniform float u_step_factor;
uniform float u_max_dist;    // <= 0: the primary ray stops where it leaves the scene's box

layout(std430, binding = 0) writeonly buffer Result { float result[]; };

const float MISS = 0.0, HIT = 1.0, UNRESOLVED = 2.0;
const float INF = 1.0 / 0.0;

void store(int plane, int pixel, float value) { result[plane * u_size.x * u_size.y + pixel] = value; }


// Marches of all kinds share this: from o along unit d, hit when the DE drops
// below u_eps * (base + s) (the footprint of the whole path so far), done at
// s > sEnd. withGround: the ground counts (primary and mirror rays);
// shadow rays test the tetrahedra only (see march_lit.py). Returns the status.
struct Hit { float s; int steps; float glow; bool onGround; vec3 local; float penumbra; };

float march(vec3 o, vec3 d, float base, float sEnd, bool withGround, bool soft, out Hit h) {
    h.s = 0.0; h.steps = 0; h.glow = INF; h.onGround = false; h.penumbra = 1.0;
    for (int i = 0; i < u_max_steps; i++) {
        vec3 p = o + h.s * d;
        float tetra;
        vec3 local;
        bool ground = false;
        float dist = withGround ? sceneDE(p, ground, tetra, local) : tetraDE(p, local);
        if (!withGround) tetra = dist;
        h.steps++;
        h.glow = min(h.glow, tetra);
        if (dist < u_eps * (base + h.s)) { h.onGround = ground; h.local = local; h.penumbra = 0.0; return HIT; }
        // Quilez's penumbra: the closest approach seen from the start, relative to the way gone.
        if (soft && h.s > 0.0) h.penumbra = min(h.penumbra, clamp(PENUMBRA_K * dist / h.s, 0.0, 1.0));
        h.s += dist * u_step_factor;
        if (h.s > sEnd) return MISS;
    }
    return UNRESOLVED;
}

const vec3 SCENE_LO = vec3(-LIT_GROUND_HALF, LIT_GROUND_Y - LIT_MARGIN, -LIT_GROUND_HALF) - LIT_MARGIN;
const vec3 SCENE_HI = vec3(LIT_GROUND_HALF, LIT_TOP, LIT_GROUND_HALF) + LIT_MARGIN;
const vec3 TETRA_LO = vec3(-LIT_TILES_HALF, -LIT_BOX_HALF, -LIT_TILES_HALF) - LIT_MARGIN;
const vec3 TETRA_HI = vec3(LIT_TILES_HALF, LIT_BOX_HALF, LIT_TILES_HALF) + LIT_MARGIN;

// Counters of one pixel, summed by the host into stats.
struct Counts { int shadowSteps, aoEvals, mirrorSteps, shadowRays, mirrorRays, extraEvals, refractionSteps,
                refractionRays, lensSteps, lensRays; bool unresolved; };

// Visibility of each light from the surface point p (normal n, path length base).
void shadows(vec3 p, vec3 n, float base, inout Counts c, out float vis[MAX_LIGHTS], out bool blocked0) {
    vis = float[MAX_LIGHTS](1.0, 1.0, 1.0, 1.0);
    blocked0 = false;
#if SHADOWS
    // Off the surface by several hit thresholds, so the march does not stop on the face it leaves.
    vec3 o = p + n * (SHADOW_OFFSET * u_eps * base);
    for (int k = 0; k < LIGHTS; k++) {
        vec3 toLight = LIGHT_POSITIONS[k] - o;
        float dist = length(toLight);
        vec3 l = toLight / dist;
        float sEnd = min(dist, boxExit(o, l, TETRA_LO, TETRA_HI));
        Hit h;
        float status = march(o, l, base, sEnd, false, SHADOWS == 2 && k == 0, h);
        c.shadowSteps += h.steps;
        c.shadowRays++;
        if (status == UNRESOLVED) c.unresolved = true;
        vis[k] = status == HIT ? 0.0 : (SHADOWS == 2 && k == 0 ? h.penumbra : 1.0);
        if (k == 0) blocked0 = status == HIT;
    }
#endif
}

// Five DE samples along the normal within AO_RADIUS: each sample's shortfall
// (h - DE) / h, the nearest weighted most (halving), normalised so 0 is fully occluded.
float fiveSampleAO(vec3 p, vec3 n, inout Counts c) {
    float occlusion = 0.0, weight = 0.5, total = 0.0;
    for (int i = 1; i <= 5; i++) {
        float h = AO_RADIUS * float(i) / 5.0;
        bool ground;
        float tetra;
        vec3 local;
        float dist = sceneDE(p + n * h, ground, tetra, local);
        occlusion += weight * clamp((h - dist) / h, 0.0, 1.0);
        total += weight;
        weight *= 0.5;
    }
    c.aoEvals += 5;
    return 1.0 - occlusion / total;
}

// Radiance of a surface point: its lights, seen through its shadows, and its albedo.
vec3 shadePoint(vec3 p, vec3 n, bool ground, vec3 local, float base, float ao, inout Counts c,
                out bool blocked0, out float vis0) {
    float vis[MAX_LIGHTS];
    shadows(p, n, base, c, vis, blocked0);
    vis0 = vis[0];
    vec3 value = radianceAt(p, n, ground, LIGHTS, vis, ao);
#if ORBIT_TRAP
    if (!ground) {  // the trap's albedo instead of ALBEDO
        value *= trapAlbedo(local) / ALBEDO;
        c.extraEvals++;
    }
#endif
    return value;
}

vec3 surfaceNormal(bool ground, vec3 local, inout Counts c) {
    if (ground) return vec3(0.0, 1.0, 0.0);
    c.extraEvals++;
    return nSierpinski(local, N_LEVEL);
}

#if REFRACTION > 0
// A march inside the solid, on the negated DE: inside a level-n leaf the
// planes DE is minus the distance to that leaf's faces (exactly, up to
// rounding: tests/scenes/test_de.py), and leaves touch only at corners, so
// -DE is the distance to the solid's boundary, a bound the ray may step.
// Hit: within the hit threshold of the face it leaves through.
float marchInside(vec3 o, vec3 d, float base, float sEnd, out Hit h) {
    h.s = 0.0; h.steps = 0; h.glow = INF; h.onGround = false; h.penumbra = 1.0;
    for (int i = 0; i < u_max_steps; i++) {
        vec3 local;
        float dist = -tetraDE(o + h.s * d, local);
        h.steps++;
        if (dist < u_eps * (base + h.s)) { h.local = local; return HIT; }
        h.s += dist * u_step_factor;
        if (h.s > sEnd) return MISS;
    }
    return UNRESOLVED;
}

// The dielectric tetrahedron seen at p (normal n, reached along d after base): through up to REFRACTION
// interfaces, each face's own shading weighted by its Fresnel reflectance (mixRefraction), the rest what the
// refracted ray (the mirror ray under total internal reflection) brings; surface0 is the first face's shading.
vec3 refracted(vec3 p, vec3 d, vec3 n, float base, vec3 surface0, inout Counts c) {
    vec3 surfaces[REFRACTION];
    float weights[REFRACTION];
    surfaces[0] = surface0;
    vec3 deepest = surface0;
    int depth = 0;
    for (int k = 0; k < REFRACTION; k++) {
        vec3 onward;
        bool entering;
        weights[k] = dielectric(d, n, IOR, onward, entering);
        bool inward = dot(onward, n) < 0.0;  // the onward ray goes into the solid
        vec3 o = p + n * ((inward ? -1.0 : 1.0) * SHADOW_OFFSET * u_eps * base);
        Hit m;
        float status = inward ? marchInside(o, onward, base, boxExit(o, onward, TETRA_LO, TETRA_HI), m)
                              : march(o, onward, base, boxExit(o, onward, SCENE_LO, SCENE_HI), true, false, m);
        c.refractionSteps += m.steps;
        c.refractionRays++;
        depth = k + 1;
        if (status != HIT) {
            if (status == UNRESOLVED) c.unresolved = true;
            deepest = SKY;
            break;
        }
        p = o + m.s * onward;
        base += m.s;
        d = onward;
        n = surfaceNormal(m.onGround, m.local, c);
        bool blocked;
        float vis;
        deepest = shadePoint(p, n, m.onGround, m.local, base, 1.0, c, blocked, vis);
        if (m.onGround) break;  // the ground is opaque
        if (k + 1 < REFRACTION) surfaces[k + 1] = deepest;
    }
    for (int k = depth - 1; k >= 0; k--) deepest = mixRefraction(surfaces[k], deepest, weights[k], false);
    return deepest;
}
#endif

// What the ray from o along unit dir brings, every effect followed: its first march (h, status), that
// surface's normal, light-0 shadow and visibility and AO. follow false: the first march and normal only.
vec3 rayRadiance(vec3 o, vec3 dir, float sEnd, bool follow, inout Counts c, out Hit h, out float status,
                 out vec3 normal, out bool blocked0, out float vis0, out float ao) {
    status = march(o, dir, 0.0, sEnd, true, false, h);
    normal = vec3(0.0);
    blocked0 = false;
    vis0 = 1.0;
    ao = 1.0;
    if (status != HIT) return SKY;
    vec3 p = o + h.s * dir;
    normal = surfaceNormal(h.onGround, h.local, c);
    if (!follow) return SKY;
#if AO_METHOD == 1
    ao = clamp(1.0 - float(h.steps) / AO_STEPS_SCALE, 0.0, 1.0);
#elif AO_METHOD == 2
    ao = fiveSampleAO(p, normal, c);
#endif
    // locals[b]: what bounce b's surface shows by itself; mixed from the deepest back.
    vec3 locals[REFLECTIONS + 1];
    bool grounds[REFLECTIONS + 1];
    locals[0] = shadePoint(p, normal, h.onGround, h.local, h.s, ao, c, blocked0, vis0);
    grounds[0] = h.onGround;
    vec3 deepest = locals[0];
#if REFLECTIONS > 0
    int depth = 0;
    vec3 d = dir, n = normal;
    float base = h.s;
    bool ground = h.onGround;
    for (int b = 1; b <= REFLECTIONS && !ground; b++) {  // the ground does not reflect
        vec3 r = d - 2.0 * dot(d, n) * n;
        vec3 o = p + n * (SHADOW_OFFSET * u_eps * base);
        Hit m;
        float mirrored = march(o, r, base, boxExit(o, r, SCENE_LO, SCENE_HI), true, false, m);
        c.mirrorSteps += m.steps;
        c.mirrorRays++;
        depth = b;
        if (mirrored != HIT) {
            if (mirrored == UNRESOLVED) c.unresolved = true;
            deepest = SKY;
            break;
        }
        p = o + m.s * r;
        base += m.s;
        d = r;
        ground = m.onGround;
        n = surfaceNormal(ground, m.local, c);
        bool blocked;
        float vis;
        // Mirrored surfaces get no ambient occlusion of their own (ao 1).
        deepest = shadePoint(p, n, ground, m.local, base, 1.0, c, blocked, vis);
        if (b < REFLECTIONS) { locals[b] = deepest; grounds[b] = ground; }
    }
    // deepest is the last surface (or the sky) seen; fold back with mixReflection.
    for (int b = depth - 1; b >= 0; b--) deepest = mixReflection(locals[b], deepest, grounds[b]);
#endif
#if REFRACTION > 0
    if (!h.onGround) deepest = refracted(p, dir, normal, h.s, deepest, c);
#endif
    return deepest;
}

#if DOF
uniform vec2 u_lens[DOF_SAMPLES];  // samplers.lens_points: points of the unit disk
#endif

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    if (pixel.x >= u_size.x || pixel.y >= u_size.y) return;
    int index = pixel.y * u_size.x + pixel.x;
    float aspect = float(u_size.x) / float(u_size.y);
    float x = ((float(pixel.x) + 0.5) / float(u_size.x) * 2.0 - 1.0) * u_tan_half_fov * aspect;
    float y = (1.0 - (float(pixel.y) + 0.5) / float(u_size.y) * 2.0) * u_tan_half_fov;
    vec3 dir = normalize(u_forward + x * u_right + y * u_up);

    // Every ray takes at least its first step, so a miss always has a glow.
    float sEnd = boxExit(u_eye, dir, SCENE_LO, SCENE_HI);
    if (u_max_dist > 0.0) sEnd = min(sEnd, u_max_dist);
    Counts c = Counts(0, 0, 0, 0, 0, 0, 0, 0, 0, 0, false);
    Hit h;
    float status, vis0, ao;
    vec3 normal;
    bool blocked0;
    // With depth of field the pinhole ray gives the maps (depth, status, normal) and the lens rays the colour.
    vec3 value = rayRadiance(u_eye, dir, sEnd, DOF == 0, c, h, status, normal, blocked0, vis0, ao);
#if DOF
    value = vec3(0.0);
    for (int k = 0; k < DOF_SAMPLES; k++) {
        // Camera.lens_rays: from the lens point, through the pinhole ray's point on the plane in focus.
        vec3 o = u_eye + DOF_APERTURE * (u_lens[k].x * u_right + u_lens[k].y * u_up);
        float lx = x - DOF_APERTURE * u_lens[k].x / DOF_FOCUS, ly = y - DOF_APERTURE * u_lens[k].y / DOF_FOCUS;
        vec3 d = normalize(u_forward + lx * u_right + ly * u_up);
        float end = boxExit(o, d, SCENE_LO, SCENE_HI);
        if (u_max_dist > 0.0) end = min(end, u_max_dist);
        Hit lens;
        float lensStatus, lensVis, lensAo;
        vec3 lensNormal;
        bool lensBlocked;
        value += rayRadiance(o, d, end, true, c, lens, lensStatus, lensNormal, lensBlocked, lensVis, lensAo);
        c.lensSteps += lens.steps;
        c.lensRays++;
        if (lensStatus == UNRESOLVED) c.unresolved = true;
    }
    value /= float(DOF_SAMPLES);
#endif
    if (c.unresolved) status = UNRESOLVED;
    store(PLANE_DEPTH, index, status == MISS ? INF : h.s);
    store(PLANE_STATUS, index, status);
    store(PLANE_STEPS, index, float(h.steps));
    store(PLANE_NORMAL + 0, index, normal.x);
    store(PLANE_NORMAL + 1, index, normal.y);
    store(PLANE_NORMAL + 2, index, normal.z);
    store(PLANE_RADIANCE + 0, index, value.x);
    store(PLANE_RADIANCE + 1, index, value.y);
    store(PLANE_RADIANCE + 2, index, value.z);
    store(PLANE_GROUND, index, status == HIT && h.onGround ? 1.0 : 0.0);
    store(PLANE_SHADOW, index, blocked0 ? 1.0 : 0.0);
    store(PLANE_VISIBILITY, index, vis0);
    store(PLANE_AO, index, status == HIT ? ao : 1.0);
    store(PLANE_GLOW, index, status == MISS ? h.glow : 0.0);
    store(PLANE_SHADOW_STEPS, index, float(c.shadowSteps));
    store(PLANE_AO_EVALS, index, float(c.aoEvals));
    store(PLANE_MIRROR_STEPS, index, float(c.mirrorSteps));
    store(PLANE_SHADOW_RAYS, index, float(c.shadowRays));
    store(PLANE_MIRROR_RAYS, index, float(c.mirrorRays));
    store(PLANE_EXTRA_EVALS, index, float(c.extraEvals));
    store(PLANE_REFRACTION_STEPS, index, float(c.refractionSteps));
    store(PLANE_REFRACTION_RAYS, index, float(c.refractionRays));
    store(PLANE_LENS_STEPS, index, float(c.lensSteps));
    store(PLANE_LENS_RAYS, index, float(c.lensRays));
}
