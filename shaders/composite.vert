#version 330 core
// A textured rectangle in normalised device coordinates (the GUI's cached interface layer).
uniform vec4 u_rect;  // x0, y0, x1, y1 in NDC
uniform vec4 u_uv;    // u0, v0, u1, v1
out vec2 v_uv;
void main() {
    vec2 c = vec2(gl_VertexID & 1, gl_VertexID >> 1);  // (0,0) (1,0) (0,1) (1,1): a strip
    gl_Position = vec4(mix(u_rect.xy, u_rect.zw, c), 0.0, 1.0);
    v_uv = mix(u_uv.xy, u_uv.zw, c);
}
