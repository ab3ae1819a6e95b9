#version 330 core
// Hopper walls (revolved axisymmetric segments, rectangles, meshes) and their outlines.
layout(location = 0) in vec3 position;  // world (m)
layout(location = 1) in vec3 normal;    // world, unit (unused for lines)

uniform mat4 u_view;
uniform mat4 u_proj;

out vec3 v_world;
out vec3 v_normal;  // view space

void main() {
    v_world = position;
    v_normal = mat3(u_view) * normal;
    gl_Position = u_proj * u_view * vec4(position, 1.0);
}
