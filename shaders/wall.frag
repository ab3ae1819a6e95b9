#version 330 core
// Translucent, two-sided lit walls (u_lit) or flat lines; the cut-away half is discarded.
in vec3 v_world;
in vec3 v_normal;

uniform vec4 u_colour;     // sRGB + alpha
uniform bool u_lit;
uniform bool u_cut;
uniform vec4 u_cut_plane;
uniform vec3 u_light;      // view space, unit

out vec4 frag_colour;

void main() {
    if (u_cut && dot(u_cut_plane.xyz, v_world) + u_cut_plane.w < -1e-6) discard;
    vec3 c = u_colour.rgb;
    if (u_lit) {
        vec3 n = normalize(v_normal);
        c *= 0.55 + 0.45 * abs(dot(n, u_light));
    }
    frag_colour = vec4(c, u_colour.a);
}
