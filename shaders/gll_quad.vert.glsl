#version 430 core
// GlLikelihood image passes: one triangle covering the viewport. Fragment shaders address
// their output texel by gl_FragCoord, so no attributes or varyings are needed.
void main() {
  vec2 corner = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
  gl_Position = vec4(corner * 2.0 - 1.0, 0.0, 1.0);
}
