// bfs_rebase: for splitting a frontier into batches. Mode 0: n node records whose query and photon
// offsets drop by word 3 and word 4; mode 1: n node ids that drop by word 3. Twin: level::rebase.
#version 450
#extension GL_GOOGLE_include_directive : require
#include "bfs.glsl"

layout(local_size_x_id = 0) in;
layout(std430, binding = 0) buffer Words { uint words[]; };

void main() {
    uint i = element_index();
    if (i >= params.n) {
        return;
    }
    if (params.mode == 0u) {
        words[i * NODE_WORDS + N_Q_OFF] -= params.radius_bits;
        words[i * NODE_WORDS + N_P_OFF] -= params.word4;
    } else {
        words[i] -= params.radius_bits;
    }
}
