#version 330 core
// Dear ImGui's draw lists: 2D positions in pixels, a font/white texel, a vertex colour.
layout(location = 0) in vec2 position;
layout(location = 1) in vec2 uv;
layout(location = 2) in vec4 colour;

uniform mat4 u_proj;  // pixels (top-left origin) -> clip

out vec2 v_uv;
out vec4 v_colour;

void main() {
    v_uv = uv;
    v_colour = colour;
    gl_Position = u_proj * vec4(position, 0.0, 1.0);
}
