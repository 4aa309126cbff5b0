// bfs_radiance: AddRadiance over the leaves. One workgroup per work item (a chunk of WG queries of
// one leaf, found by binary search over the leaves' first work items); the leaf's photons are
// staged through shared memory in tiles of WG. Each query continues its flux sum (over earlier
// photon groups and dispatches; zero at first) with the leaf's photons word4 .. word4 +
// RADIANCE_PHOTONS in leaf order (ascending photon index, the order of the CPU
// searches) with the photons in range that it accepts (facing its front, landed on a surface whose
// normal agrees within 60 degrees, depth within its limit: crate::accepts, the same operations in
// the same order) within its own radius (the fourth word of its flux sum, written back
// unchanged), writes the sum back and adds its hit count and the pairs tested, all at its own
// index: one writer per query, no atomics, deterministic. The host applies filter and
// normalisation. In mode MODE_WEIGHTED the queries are glossy: a photon counts without the facing
// test and adds its flux times the query's BSDF (its lobe record, binding 9: lobe.glsl). In mode
// MODE_PAIRS each query instead lists the photons in range: the indices of those numbered (in leaf
// order, past the hits it has counted so far) within the window [stall_levels, children) of the
// push words go to its region of binding 11 (from its offset in binding 10); no sum is written. Twin: level::radiance.
#version 450
#extension GL_GOOGLE_include_directive : require
#include "bfs.glsl"
#include "lobe.glsl"

layout(local_size_x_id = 0) in;
layout(std430, binding = 0) readonly buffer Leaves { uint leaves[]; };
layout(std430, binding = 1) readonly buffer Partitioned { vec4 qp[]; };
// Leaf photon elements: position xyz and the photon's index (w, as bits).
layout(std430, binding = 2) readonly buffer LeafElements { vec4 leaf_pe[]; };
// Query normal xyz and its photon depth limit (w, as bits).
layout(std430, binding = 3) readonly buffer QueryNormals { vec4 q_normal[]; };
// Photon direction of arrival xyz and its octahedral surface normal (w, as bits).
layout(std430, binding = 4) readonly buffer PhotonDirections { vec4 p_dir[]; };
// Photon flux xyz and its depth (w, as bits).
layout(std430, binding = 5) readonly buffer PhotonFlux { vec4 p_flux[]; };
// Per-query flux sums so far (xyz) and the query's radius (w, f32), read and written back.
layout(std430, binding = 6) buffer Sums { vec4 sums[]; };
layout(std430, binding = 7) buffer Hits { uint hits_out[]; };
layout(std430, binding = 8) buffer Tested { uint tested[]; };
// MODE_WEIGHTED: per query, its lobe record (LOBE_WORDS words: simppm_search::lobe::Lobe).
layout(std430, binding = 9) readonly buffer Lobes { uint lobe_words[]; };
// MODE_PAIRS: per query, where its photons in range start in binding 11.
layout(std430, binding = 10) readonly buffer PairOffsets { uint pair_offsets[]; };
layout(std430, binding = 11) writeonly buffer Pairs { uint pairs_out[]; };

shared vec4 s_pos[WG];
shared vec4 s_dir[WG];
shared vec4 s_flux[WG];
shared vec3 s_nrm[WG];

// crate::decode_normal: exact (every component a multiple of 2^-15), so no rounding can differ.
vec3 decode_normal(uint bits) {
    float x = float(int(bits << 16u) >> 16) * (1.0 / 32768.0);
    float y = float(int(bits) >> 16) * (1.0 / 32768.0);
    precise float z = 1.0 - abs(x) - abs(y);
    if (z < 0.0) {
        float sx = x >= 0.0 ? 1.0 : -1.0;
        float sy = y >= 0.0 ? 1.0 : -1.0;
        precise float fx = (1.0 - abs(y)) * sx;
        precise float fy = (1.0 - abs(x)) * sy;
        return vec3(fx, fy, z);
    }
    return vec3(x, y, z);
}

Lobe load_lobe(uint index) {
    uint o = index * LOBE_WORDS;
    Lobe l;
    l.t = RECORD_VEC3(lobe_words, o);
    l.b = RECORD_VEC3(lobe_words, o + 3u);
    l.n = RECORD_VEC3(lobe_words, o + 6u);
    l.wo = RECORD_VEC3(lobe_words, o + 9u);
    l.alpha = uintBitsToFloat(lobe_words[o + 12u]);
    l.kind = lobe_words[o + 13u];
    l.a = RECORD_VEC3(lobe_words, o + 14u);
    l.c = RECORD_VEC3(lobe_words, o + 17u);
    return l;
}

void main() {
    uint w = group_index();
    if (w >= params.n) {
        return; // uniform across the workgroup
    }
    uint lo = 0u;
    uint hi = params.word7 - 1u;
    while (lo < hi) {
        uint mid = (lo + hi + 1u) / 2u;
        if (leaves[mid * LEAF_WORDS + L_W_OFF] <= w) {
            lo = mid;
        } else {
            hi = mid - 1u;
        }
    }
    uint l = lo * LEAF_WORDS;
    uint q_off = leaves[l + L_Q_OFF];
    uint q_cnt = leaves[l + L_Q_CNT];
    uint p_off = leaves[l + L_P_OFF];
    uint p_cnt = leaves[l + L_P_CNT];
    uint p_begin = params.word4;
    if (p_begin >= p_cnt) {
        return; // uniform: the workgroup's queries share one leaf
    }
    uint p_end = min(p_cnt, p_begin + RADIANCE_PHOTONS);
    uint lane = gl_LocalInvocationID.x;
    uint local = (w - leaves[l + L_W_OFF]) * WG + lane;
    bool is_active = local < q_cnt;
    vec3 q = vec3(0.0);
    vec3 normal = vec3(0.0);
    uint depth_limit = 0u;
    uint index = 0u;
    bool weighted = (params.mode & MODE_WEIGHTED) != 0u;
    bool list = (params.mode & MODE_PAIRS) != 0u;
    uint cursor = 0u;
    uint offset = 0u;
    Lobe lobe;
    if (is_active) {
        vec4 e = qp[q_off + local];
        q = e.xyz;
        index = floatBitsToUint(e.w);
        vec4 nq = q_normal[index];
        normal = nq.xyz;
        depth_limit = floatBitsToUint(nq.w);
        if (weighted) {
            lobe = load_lobe(index);
        }
    }
    precise float r2 = 0.0;
    float r = 0.0;
    precise float sx = 0.0;
    precise float sy = 0.0;
    precise float sz = 0.0;
    if (is_active) {
        vec4 s = sums[index];
        sx = s.x;
        sy = s.y;
        sz = s.z;
        r = s.w;
        r2 = r * r;
        if (list) {
            cursor = hits_out[index];
            offset = pair_offsets[index];
        }
    }
    uint hits = 0u;
    for (uint tile = p_begin; tile < p_end; tile += WG) {
        uint k = tile + lane;
        if (k < p_end) {
            vec4 e = leaf_pe[p_off + k];
            uint pi = floatBitsToUint(e.w);
            s_pos[lane] = e;
            vec4 d = p_dir[pi];
            s_dir[lane] = d;
            s_nrm[lane] = decode_normal(floatBitsToUint(d.w));
            s_flux[lane] = p_flux[pi];
        }
        barrier();
        uint m = min(WG, p_end - tile);
        if (is_active) {
            for (uint j = 0u; j < m; j++) {
                vec3 p = s_pos[j].xyz;
                precise float dx = p.x - q.x;
                precise float dy = p.y - q.y;
                precise float dz = p.z - q.z;
                precise float d2 = dx * dx + dy * dy + dz * dz;
                if (d2 < r2 && list) {
                    uint k = cursor + hits;
                    if (k >= params.stall_levels && k < params.children) {
                        pairs_out[offset + k - params.stall_levels] = floatBitsToUint(s_pos[j].w);
                    }
                    hits++;
                } else if (d2 < r2) {
                    hits++;
                    vec3 dir = s_dir[j].xyz;
                    vec3 pn = s_nrm[j];
                    vec4 fd = s_flux[j];
                    precise float facing = normal.x * dir.x + normal.y * dir.y + normal.z * dir.z;
                    precise float c = normal.x * pn.x + normal.y * pn.y + normal.z * pn.z;
                    precise float nn = pn.x * pn.x + pn.y * pn.y + pn.z * pn.z;
                    precise float c2 = c * c;
                    precise float lim = NORMAL_COS2_MIN * nn;
                    bool agrees = c > 0.0 && c2 > lim && floatBitsToUint(fd.w) <= depth_limit;
                    if (weighted) {
                        if (agrees) {
                            vec3 f = lobe_eval(lobe, dir);
                            vec3 flux = fd.xyz;
                            precise float wx = flux.x * f.x;
                            precise float wy = flux.y * f.y;
                            precise float wz = flux.z * f.z;
                            sx = sx + wx;
                            sy = sy + wy;
                            sz = sz + wz;
                        }
                    } else if (facing > 0.0 && agrees) {
                        vec3 flux = fd.xyz;
                        sx = sx + flux.x;
                        sy = sy + flux.y;
                        sz = sz + flux.z;
                    }
                }
            }
        }
        barrier();
    }
    if (is_active) {
        if (!list) {
            sums[index] = vec4(sx, sy, sz, r);
        }
        hits_out[index] += hits;
        tested[index] += p_end - p_begin;
    }
}
