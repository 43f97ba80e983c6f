// Shadow-map pass: the distance from the point light to the nearest occluder
// of each texel. Stored as the radial distance, not window depth, so the main
// pass compares it with its own distance to the light directly, in world
// units, whatever the light frustum's near and far.
uniform vec3 u_light;
in vec3 v_world;
layout(location = 0) out float out_distance;

void main() {
    out_distance = length(v_world - u_light);
}
