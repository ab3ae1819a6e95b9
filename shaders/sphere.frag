#version 330 core
#extension GL_ARB_conservative_depth : enable
// Ray-sphere intersection per fragment: discard outside the silhouette, write the true depth
// of the hit point (so spheres cut each other correctly), light with ambient + Lambert +
// Blinn-Phong specular. The lighting constants are the renderer's (render/renderer.h).
// With u_aa (a multisampled target with alpha-to-coverage), alpha falls from 1 to 0 across
// the silhouette's last pixel, which the hardware turns into partial sample coverage: smooth
// edges without sorting and without shading every sample.
// With FAST_DEPTH (the GUI on a software renderer) the true depth is not written: a sphere
// keeps its quad's depth (its nearest point), which lets the depth test reject hidden
// fragments before they are shaded; the spheres are then drawn front to back.
in vec3 v_pos;
flat in vec3 v_centre;
flat in float v_radius;
flat in vec3 v_colour;

uniform mat4 u_proj;
uniform bool u_ortho;
uniform vec3 u_light;      // view space, unit, towards the light
uniform float u_ambient;
uniform float u_diffuse;
uniform float u_specular;
uniform float u_shininess;
uniform bool u_aa;

out vec4 frag_colour;
#if defined(GL_ARB_conservative_depth) && !defined(FAST_DEPTH)
layout(depth_greater) out float gl_FragDepth;
#endif

void main() {
    vec3 ro = u_ortho ? vec3(v_pos.xy, 0.0) : vec3(0.0);
    vec3 rd = u_ortho ? vec3(0.0, 0.0, -1.0) : normalize(v_pos);
    vec3 oc = ro - v_centre;
    float b = dot(oc, rd);
    float c = dot(oc, oc) - v_radius * v_radius;
    float h = b * b - c;
    float alpha = 1.0;
    if (u_aa) {
        float perp = sqrt(max(dot(oc, oc) - b * b, 0.0));  // ray to centre, across the line of sight
        float px = max(fwidth(perp), 1e-12);
        alpha = clamp((v_radius - perp) / px + 0.5, 0.0, 1.0);
        if (alpha <= 0.0) discard;
    } else if (h < 0.0) {
        discard;
    }
    float t = h >= 0.0 ? -b - sqrt(h) : -b;
    vec3 hit = ro + t * rd;
    vec3 n = normalize(hit - v_centre);
#ifndef FAST_DEPTH
    vec4 clip = u_proj * vec4(hit, 1.0);
    gl_FragDepth = 0.5 * (clip.z / clip.w) + 0.5;
#endif

    vec3 V = -rd;
    vec3 H = normalize(u_light + V);
    float lambert = max(dot(n, u_light), 0.0);
    float spec = lambert > 0.0 ? pow(max(dot(n, H), 0.0), u_shininess) : 0.0;
    frag_colour = vec4(v_colour * (u_ambient + u_diffuse * lambert) + vec3(u_specular * spec), alpha);
}
