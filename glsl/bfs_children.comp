// bfs_children: one invocation per child c = 2 node + side: its record (query range, photon count,
// box, stall count, status) and its entries in the six count columns (counts[k C + c]; child 0 also
// writes the trailing zero at counts[6 C]); a leaf raises max_leaf (atomic maximum) to its photon
// count, which sizes the radiance dispatches. Twin: level::children.
#version 450
#extension GL_GOOGLE_include_directive : require
#include "bfs.glsl"

layout(local_size_x_id = 0) in;
// Queries per radiance work item (simppm_search::twins::bfs::RADIANCE_WORKGROUP).
layout(constant_id = 1) const uint RADIANCE_WG = 64;
layout(std430, binding = 0) readonly buffer Nodes { uint nodes[]; };
layout(std430, binding = 1) readonly buffer SplitCounts { uint split_counts[]; };
layout(std430, binding = 2) readonly buffer Boxes { uint boxes[]; };
layout(std430, binding = 3) readonly buffer LeftFlags { uint fl[]; };
layout(std430, binding = 4) readonly buffer LeftRanks { uint rl[]; };
layout(std430, binding = 5) readonly buffer RightFlags { uint fr[]; };
layout(std430, binding = 6) readonly buffer RightRanks { uint rr[]; };
layout(std430, binding = 7) writeonly buffer Children { uint children[]; };
layout(std430, binding = 8) writeonly buffer Counts { uint counts[]; };
layout(std430, binding = 9) buffer MaxLeaf { uint max_leaf; };

void main() {
    uint c = element_index();
    uint n = params.n;
    if (c >= n) {
        return;
    }
    uint id = c / 2u;
    uint side = c % 2u;
    uint base = id * NODE_WORDS;
    uint q_off = nodes[base + N_Q_OFF];
    uint q_cnt = nodes[base + N_Q_CNT];
    uint p_off = nodes[base + N_P_OFF];
    uint p_cnt = nodes[base + N_P_CNT];
    uint left_count = split_counts[id];
    uint cq_off = side == 0u ? q_off : q_off + left_count;
    uint cq_cnt = side == 0u ? left_count : q_cnt - left_count;
    uint cp_cnt = 0u;
    if (p_cnt != 0u) {
        uint last = p_off + p_cnt - 1u;
        cp_cnt = side == 0u ? rl[last] + fl[last] : rr[last] + fr[last];
    }
    uint stalled = 0u;
    if ((params.mode & MODE_ROOT) == 0u && cp_cnt == p_cnt) {
        stalled = nodes[base + N_STALLED] + 1u;
    }
    uvec3 lo_bits = uvec3(0x7f800000u);
    uvec3 hi_bits = uvec3(0xff800000u);
    if (cq_cnt != 0u) {
        uint b = c * 6u;
        lo_bits = uvec3(boxes[b], boxes[b + 1u], boxes[b + 2u]);
        hi_bits = uvec3(boxes[b + 3u], boxes[b + 4u], boxes[b + 5u]);
    }
    float extent;
    longest_axis(uintBitsToFloat(lo_bits), uintBitsToFloat(hi_bits), extent);
    uint st = ST_ACTIVE;
    if (cq_cnt == 0u || cp_cnt == 0u) {
        st = ST_DROP;
    } else if ((cq_cnt <= params.word4 && extent <= uintBitsToFloat(params.word7)) || extent <= 0.0
               || stalled >= params.stall_levels
               || (params.mode & MODE_FORCE_LEAVES) != 0u) {
        st = ST_LEAF;
    }
    uint r = c * NODE_WORDS;
    children[r + N_Q_OFF] = cq_off;
    children[r + N_Q_CNT] = cq_cnt;
    children[r + N_P_OFF] = 0u;
    children[r + N_P_CNT] = cp_cnt;
    for (uint k = 0u; k < 3u; k++) {
        children[r + N_MIN + k] = lo_bits[k];
        children[r + N_MAX + k] = hi_bits[k];
    }
    children[r + N_STALLED] = stalled;
    children[r + N_STATUS] = st;
    bool is_active = st == ST_ACTIVE;
    bool is_leaf = st == ST_LEAF;
    counts[COL_ACTIVE * n + c] = is_active ? 1u : 0u;
    counts[COL_ACTIVE_QUERIES * n + c] = is_active ? cq_cnt : 0u;
    counts[COL_ACTIVE_PHOTONS * n + c] = is_active ? cp_cnt : 0u;
    counts[COL_LEAVES * n + c] = is_leaf ? 1u : 0u;
    counts[COL_LEAF_PHOTONS * n + c] = is_leaf ? cp_cnt : 0u;
    if (is_leaf) {
        atomicMax(max_leaf, cp_cnt);
    }
    counts[COL_LEAF_WORK * n + c] = is_leaf ? (cq_cnt + RADIANCE_WG - 1u) / RADIANCE_WG : 0u;
    if (c == 0u) {
        counts[COLUMNS * n] = 0u;
    }
}
