#version 330 core
// Ray-cast sphere impostors: one instanced quad per particle. The quad lies in the plane
// tangent to the sphere at its point nearest the eye (perpendicular to the line of sight to the
// centre), just large enough to hold the silhouette: under perspective, at distance d - r from
// the eye, a half-size of (d - r) r / sqrt(d^2 - r^2); plus a pixel for the smoothed edge
// when there is one (u_pixel is 0 without alpha-to-coverage).
// Every point of the sphere lies behind the quad, so the depth sphere.frag writes is never
// nearer than the quad's (depth_greater). sphere.frag intersects the view ray with the sphere.
layout(location = 0) in vec2 corner;         // per vertex: (-1,-1) (1,-1) (-1,1) (1,1)
layout(location = 1) in vec4 centre_radius;  // per instance: world centre (m), radius (m)
layout(location = 2) in vec4 colour;         // per instance: sRGB, unorm8

uniform mat4 u_view;
uniform mat4 u_proj;
uniform bool u_ortho;
uniform bool u_cut;        // cut-away on: hide particles with dot(plane.xyz, c) + plane.w < 0
uniform vec4 u_cut_plane;
uniform float u_pixel;     // size of a pixel (m): at unit depth (perspective), or absolute (orthographic)

out vec3 v_pos;            // view-space point on the quad
flat out vec3 v_centre;    // view-space centre
flat out float v_radius;
flat out vec3 v_colour;

void main() {
    vec3 c = centre_radius.xyz;
    float r = centre_radius.w;
    if (u_cut && dot(u_cut_plane.xyz, c) + u_cut_plane.w < 0.0) {
        gl_Position = vec4(2.0, 2.0, 2.0, 1.0);  // all four corners at one point: no area
        return;
    }
    vec3 C = (u_view * vec4(c, 1.0)).xyz;
    vec3 pos;
    if (u_ortho) {
        pos = C + vec3(corner * (r + u_pixel), r);  // in front; one pixel of room for the smoothed edge
    } else {
        float d = length(C);
        vec3 w = C / d;
        vec3 u = normalize(cross(abs(w.y) < 0.99 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0), w));
        vec3 v = cross(w, u);
        float f = max(d - r, 1e-6 * d);  // the tangent plane at the sphere's nearest point
        float s = f * r / sqrt(max(d * d - r * r, 1e-12 * d * d)) + u_pixel * f;
        pos = C - r * w + s * (corner.x * u + corner.y * v);
    }
    v_pos = pos;
    v_centre = C;
    v_radius = r;
    v_colour = colour.rgb;
    gl_Position = u_proj * vec4(pos, 1.0);
}
