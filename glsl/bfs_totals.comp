// bfs_totals: the total of each count column from their joint exclusive scan (one invocation):
// the only words the host reads back between levels. Twin: level::totals.
#version 450
#extension GL_GOOGLE_include_directive : require
#include "bfs.glsl"

layout(local_size_x_id = 0) in;
layout(std430, binding = 0) readonly buffer Scan { uint s[]; };
layout(std430, binding = 1) writeonly buffer Totals { uint totals[]; };

void main() {
    if (element_index() != 0u) {
        return;
    }
    uint n = params.children;
    for (uint k = 0u; k < COLUMNS; k++) {
        totals[k] = s[(k + 1u) * n] - s[k * n];
    }
}
