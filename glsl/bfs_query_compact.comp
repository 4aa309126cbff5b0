// bfs_query_compact: the query elements of active children, in order, into the next level's
// buffers, with their next node ids. Twin: level::query_compact.
#version 450
#extension GL_GOOGLE_include_directive : require
#include "bfs.glsl"

layout(local_size_x_id = 0) in;
layout(std430, binding = 0) readonly buffer Partitioned { uvec4 qp[]; };
layout(std430, binding = 1) readonly buffer QueryChildren { uint qc[]; };
layout(std430, binding = 2) readonly buffer Children { uint children[]; };
layout(std430, binding = 3) readonly buffer Scan { uint s[]; };
layout(std430, binding = 4) writeonly buffer NextElements { uvec4 next_qe[]; };
layout(std430, binding = 5) writeonly buffer NextNodes { uint next_qn[]; };

uint column_offset(uint k, uint c) {
    uint n = params.children;
    return s[k * n + c] - s[k * n];
}

void main() {
    uint i = element_index();
    if (i >= params.n) {
        return;
    }
    uint c = qc[i];
    uint r = c * NODE_WORDS;
    if (children[r + N_STATUS] != ST_ACTIVE) {
        return;
    }
    uint dst = column_offset(COL_ACTIVE_QUERIES, c) + (i - children[r + N_Q_OFF]);
    next_qe[dst] = qp[i];
    next_qn[dst] = column_offset(COL_ACTIVE, c);
}
