// Shared layout of the breadth-first search's level kernels (bfs_*.comp). The record layouts,
// push-constant words and constants mirror crates/simppm-search/src/twins/bfs.rs, whose CPU twins
// perform the same float operations in the same order (`precise` forbids the fused or
// reassociated forms that would round differently), so both backends agree bit for bit.
#ifndef SIMPPM_BFS_GLSL
#define SIMPPM_BFS_GLSL

layout(constant_id = 0) const uint WG = 256;

layout(push_constant) uniform LevelParams {
    uint n;            // elements, children or work items of this launch
    uint mode;         // MODE_* bits
    uint groups_x;     // workgroups per row of the 2-D dispatch
    uint radius_bits;  // search radius (f32 bits)
    uint word4;        // bfs_children: leaf threshold; bfs_radiance: first leaf photon; rebase: base
    uint stall_levels; // levels without shedding a photon before a node becomes a leaf
    uint children;     // 2N: length of one count column
    uint word7;        // bfs_radiance: number of leaves; bfs_children: widest leaf query box (f32 bits)
} params;

uint group_index() {
    return gl_WorkGroupID.y * params.groups_x + gl_WorkGroupID.x;
}

uint element_index() {
    return group_index() * WG + gl_LocalInvocationID.x;
}

// simppm_search::twins::bfs::RADIANCE_PHOTONS: leaf photons one radiance dispatch sums per query (lavapipe
// ends an invocation's loops after 65535 iterations in all).
#define RADIANCE_PHOTONS 32768u

// crate::NORMAL_COS2_MIN: a photon counts where its surface normal is within 60 degrees of the query's.
#define NORMAL_COS2_MIN 0.25

#define MODE_ROOT 1u
#define MODE_FORCE_LEAVES 2u
#define MODE_WEIGHTED 4u
#define MODE_PAIRS 8u

#define NODE_WORDS 12u
#define N_Q_OFF 0u
#define N_Q_CNT 1u
#define N_P_OFF 2u
#define N_P_CNT 3u
#define N_MIN 4u
#define N_MAX 7u
#define N_STALLED 10u
#define N_STATUS 11u

#define ST_DROP 0u
#define ST_LEAF 1u
#define ST_ACTIVE 2u

#define LEAF_WORDS 8u
#define L_Q_OFF 0u
#define L_Q_CNT 1u
#define L_P_OFF 2u
#define L_P_CNT 3u
#define L_W_OFF 4u

#define COL_ACTIVE 0u
#define COL_ACTIVE_QUERIES 1u
#define COL_ACTIVE_PHOTONS 2u
#define COL_LEAVES 3u
#define COL_LEAF_PHOTONS 4u
#define COL_LEAF_WORK 5u
#define COLUMNS 6u

#define RECORD_VEC3(buf, at) vec3(uintBitsToFloat(buf[(at)]), uintBitsToFloat(buf[(at) + 1u]), uintBitsToFloat(buf[(at) + 2u]))

// The axis of largest extent (ties to the lower axis) and that extent: Aabb::longest_axis.
uint longest_axis(vec3 lo, vec3 hi, out float extent) {
    precise float ex = hi.x - lo.x;
    precise float ey = hi.y - lo.y;
    precise float ez = hi.z - lo.z;
    uint axis = (ex >= ey && ex >= ez) ? 0u : (ey >= ez ? 1u : 2u);
    extent = axis == 0u ? ex : (axis == 1u ? ey : ez);
    return axis;
}

// Left of the midpoint plane; when rounding puts the plane on the minimum, the minimum goes left.
bool goes_left(float c, float lo, float hi) {
    precise float plane = 0.5 * (lo + hi);
    return plane == lo ? c <= plane : c < plane;
}

// Aabb::grown_conservatively(r).contains(p).
bool in_reach(vec3 lo, vec3 hi, float r, vec3 p) {
    float magnitude = 0.0;
    magnitude = max(magnitude, max(abs(lo.x), abs(hi.x)));
    magnitude = max(magnitude, max(abs(lo.y), abs(hi.y)));
    magnitude = max(magnitude, max(abs(lo.z), abs(hi.z)));
    // 1 + 1/4096 and 4 * f32::EPSILON, both exact.
    precise float pad = r * 1.000244140625 + magnitude * 4.76837158203125e-7;
    precise vec3 a = lo - vec3(pad);
    precise vec3 b = hi + vec3(pad);
    return p.x >= a.x && p.x <= b.x && p.y >= a.y && p.y <= b.y && p.z >= a.z && p.z <= b.z;
}

#endif
