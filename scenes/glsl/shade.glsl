// The colour rule: the GLSL twin of scenes/scene.py's radiance and shade (the
// same operations in the same order, in double precision as numpy computes;
// tests/scenes/test_shade_twins.py holds the two to each other). Its constants
// are scenes.scene.glsl_defines(), passed to the shader loader as defines:
// SHADE_LIGHT, SHADE_ALBEDO, SHADE_AMBIENT (dvec3 / double literals), BACKGROUND_RGB and
// UNRESOLVED_RGB (uvec3). Status codes are scenes/status.py's: 0 miss, 1 hit,
// 2 unresolved.

// Linear Lambert radiance of the bare scene at a unit normal: the directional
// LIGHT, ambient plus the clamped cosine (scenes.scene.radiance).
dvec3 lambertRadiance(dvec3 normal) {
    double lambert = clamp(dot(normal, SHADE_LIGHT), 0.0LF, 1.0LF);
    return SHADE_ALBEDO * (SHADE_AMBIENT + (1.0LF - SHADE_AMBIENT) * lambert);
}

// A linear radiance as 0..255 a channel: round(clip(value, 0, 1) * 255), halves
// to even as numpy's round. In double, so a float radiance quantises as the
// host quantises the same float.
uvec3 quantise(dvec3 value) {
    return uvec3(roundEven(clamp(value, dvec3(0.0LF), dvec3(1.0LF)) * 255.0LF));
}

// A pixel's colour: the background where nothing was hit, magenta where the
// renderer could not decide, the quantised radiance of a hit (shade's rule).
uvec3 pixelColour(int status, dvec3 value) {
    if (status == 0) return BACKGROUND_RGB;
    if (status == 2) return UNRESOLVED_RGB;
    return quantise(value);
}

// The colour and a code byte as one RGBA8 word (r in the lowest byte: the
// host reads the word as four uint8s, little-endian).
uint packRGBA8(uvec3 rgb, uint code) {
    return rgb.r | (rgb.g << 8) | (rgb.b << 16) | (code << 24);
}

// The colour and a code byte as a normalised RGBA8 attachment's value: k / 255
// converts back to exactly k.
vec4 unormRGBA8(uvec3 rgb, uint code) {
    return vec4(vec3(rgb), float(code)) / 255.0;
}
