// bfs_query_scatter: the stable partition of every node's queries, left child first (ranks from the
// segmented scan of the left flags); child id and child head per element; each node's left count.
// Twin: level::query_scatter.
#version 450
#extension GL_GOOGLE_include_directive : require
#include "bfs.glsl"

layout(local_size_x_id = 0) in;
layout(std430, binding = 0) readonly buffer Nodes { uint nodes[]; };
layout(std430, binding = 1) readonly buffer QueryElements { uvec4 qe[]; };
layout(std430, binding = 2) readonly buffer QueryNodes { uint qn[]; };
layout(std430, binding = 3) readonly buffer Flags { uint flags[]; };
layout(std430, binding = 4) readonly buffer LeftRanks { uint lrank[]; };
layout(std430, binding = 5) writeonly buffer Partitioned { uvec4 qp[]; };
layout(std430, binding = 6) writeonly buffer QueryChildren { uint qc[]; };
layout(std430, binding = 7) writeonly buffer ChildHeads { uint heads2[]; };
layout(std430, binding = 8) writeonly buffer SplitCounts { uint split_counts[]; };

void main() {
    uint i = element_index();
    if (i >= params.n) {
        return;
    }
    uint id = qn[i];
    uint base = id * NODE_WORDS;
    uint q_off = nodes[base + N_Q_OFF];
    uint last = q_off + nodes[base + N_Q_CNT] - 1u;
    uint left_count = lrank[last] + flags[last];
    uint rank = lrank[i];
    bool left = flags[i] != 0u;
    uint dest = left ? q_off + rank : q_off + left_count + (i - q_off - rank);
    qp[dest] = qe[i];
    qc[dest] = 2u * id + (left ? 0u : 1u);
    heads2[dest] = (dest == q_off || dest == q_off + left_count) ? 1u : 0u;
    if (i == q_off) {
        split_counts[id] = left_count;
    }
}
