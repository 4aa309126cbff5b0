// bfs_node_compact: one invocation per child: active children become the next level's nodes (with
// their new offsets), leaf children leaf records. Twin: level::node_compact.
#version 450
#extension GL_GOOGLE_include_directive : require
#include "bfs.glsl"

layout(local_size_x_id = 0) in;
layout(std430, binding = 0) readonly buffer Children { uint children[]; };
layout(std430, binding = 1) readonly buffer Scan { uint s[]; };
layout(std430, binding = 2) writeonly buffer NextNodes { uint next_nodes[]; };
layout(std430, binding = 3) writeonly buffer Leaves { uint leaves[]; };

uint column_offset(uint k, uint c) {
    uint n = params.n;
    return s[k * n + c] - s[k * n];
}

void main() {
    uint c = element_index();
    if (c >= params.n) {
        return;
    }
    uint r = c * NODE_WORDS;
    uint st = children[r + N_STATUS];
    if (st == ST_ACTIVE) {
        uint d = column_offset(COL_ACTIVE, c) * NODE_WORDS;
        for (uint k = 0u; k < NODE_WORDS; k++) {
            next_nodes[d + k] = children[r + k];
        }
        next_nodes[d + N_Q_OFF] = column_offset(COL_ACTIVE_QUERIES, c);
        next_nodes[d + N_P_OFF] = column_offset(COL_ACTIVE_PHOTONS, c);
        next_nodes[d + N_STATUS] = ST_ACTIVE;
    } else if (st == ST_LEAF) {
        uint d = column_offset(COL_LEAVES, c) * LEAF_WORDS;
        leaves[d + L_Q_OFF] = children[r + N_Q_OFF];
        leaves[d + L_Q_CNT] = children[r + N_Q_CNT];
        leaves[d + L_P_OFF] = column_offset(COL_LEAF_PHOTONS, c);
        leaves[d + L_P_CNT] = children[r + N_P_CNT];
        leaves[d + L_W_OFF] = column_offset(COL_LEAF_WORK, c);
        leaves[d + 5u] = 0u;
        leaves[d + 6u] = 0u;
        leaves[d + 7u] = 0u;
    }
}
