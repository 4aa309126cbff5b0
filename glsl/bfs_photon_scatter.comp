// bfs_photon_scatter: every photon element goes to each child that it reaches, at its rank (from the
// two segmented scans), in the next level's photon lists (active child: replication when both) or in
// the leaf photon list (leaf child). Stable: each node's photon indices stay ascending.
// Twin: level::photon_scatter.
#version 450
#extension GL_GOOGLE_include_directive : require
#include "bfs.glsl"

layout(local_size_x_id = 0) in;
layout(std430, binding = 0) readonly buffer PhotonElements { uvec4 pe[]; };
layout(std430, binding = 1) readonly buffer PhotonNodes { uint pn[]; };
layout(std430, binding = 2) readonly buffer LeftFlags { uint fl[]; };
layout(std430, binding = 3) readonly buffer LeftRanks { uint rl[]; };
layout(std430, binding = 4) readonly buffer RightFlags { uint fr[]; };
layout(std430, binding = 5) readonly buffer RightRanks { uint rr[]; };
layout(std430, binding = 6) readonly buffer Children { uint children[]; };
layout(std430, binding = 7) readonly buffer Scan { uint s[]; };
layout(std430, binding = 8) writeonly buffer NextElements { uvec4 next_pe[]; };
layout(std430, binding = 9) writeonly buffer NextNodes { uint next_pn[]; };
layout(std430, binding = 10) writeonly buffer LeafElements { uvec4 leaf_pe[]; };

uint column_offset(uint k, uint c) {
    uint n = params.children;
    return s[k * n + c] - s[k * n];
}

// The element (record e of node `node`) to child `side` at `rank`.
void place(uvec4 e, uint node, uint side, uint rank) {
    uint c = 2u * node + side;
    uint st = children[c * NODE_WORDS + N_STATUS];
    if (st == ST_ACTIVE) {
        uint dst = column_offset(COL_ACTIVE_PHOTONS, c) + rank;
        next_pe[dst] = e;
        next_pn[dst] = column_offset(COL_ACTIVE, c);
    } else if (st == ST_LEAF) {
        leaf_pe[column_offset(COL_LEAF_PHOTONS, c) + rank] = e;
    }
}

void main() {
    uint j = element_index();
    if (j >= params.n) {
        return;
    }
    // Each input read once (lavapipe runs every load of both branches, masked).
    uvec4 e = pe[j];
    uint node = pn[j];
    if (fl[j] != 0u) {
        place(e, node, 0u, rl[j]);
    }
    if (fr[j] != 0u) {
        place(e, node, 1u, rr[j]);
    }
}
