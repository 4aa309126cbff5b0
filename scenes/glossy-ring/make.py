#!/usr/bin/env python3
"""Writes glossy-ring.obj and glossy-ring.mtl: a metal ring standing on a
table, a frosted glass ball beside it and a plastic tile under the ball.
glossy-ring.toml lights it with a low spot light (the ring's inner wall
focuses it into a cardioid on the table) and a dim sky, and makes the ring
rough gold and the ball frosted glass with [[material]] tables."""
import math, os

here = os.path.dirname(os.path.abspath(__file__))
v, vn, faces = [], [], []  # faces: (material, [(vi, ni or None)])


def quad(a, b, c, d, mat):
    base = len(v)
    v.extend([a, b, c, d])
    faces.append((mat, [(base + k, None) for k in range(4)]))


# The table: a large square at y = 0, facing up (counter-clockwise from above).
s = 3.0
quad((-s, 0, -s), (-s, 0, s), (s, 0, s), (s, 0, -s), "table")
# A tile under the ball.
t = 0.45
cx, cz = 1.05, 0.35
quad((cx - t, 0.002, cz - t), (cx - t, 0.002, cz + t), (cx + t, 0.002, cz + t), (cx + t, 0.002, cz - t), "tile")

# The ring: a band of radius 0.6 (outer) / 0.56 (inner), 0.35 high, with a
# top rim; smooth normals on the walls. 512 facets: with 128 the light the
# outer wall reflects onto the table showed each facet as a streak (the
# shading normals' adjoint correction differs from facet to facet).
segs = 512
r_out, r_in, h = 0.6, 0.56, 0.35
ox, oz = -0.35, -0.1
def ring_wall(r, inward):
    base, nbase = len(v), len(vn)
    for j in range(segs):
        a = 2 * math.pi * j / segs
        x, z = math.cos(a), math.sin(a)
        v.append((ox + r * x, 0.0, oz + r * z))
        v.append((ox + r * x, h, oz + r * z))
        n = (-x, 0.0, -z) if inward else (x, 0.0, z)
        vn.append(n)
    for j in range(segs):
        k = (j + 1) % segs
        b0, t0, b1, t1 = base + 2 * j, base + 2 * j + 1, base + 2 * k, base + 2 * k + 1
        n0, n1 = nbase + j, nbase + k
        # Counter-clockwise seen from the side the normal points to.
        if inward:
            faces.append(("ring", [(b0, n0), (t0, n0), (t1, n1), (b1, n1)]))
        else:
            faces.append(("ring", [(b0, n0), (b1, n1), (t1, n1), (t0, n0)]))
ring_wall(r_out, False)
ring_wall(r_in, True)
# The rim.
base = len(v)
for j in range(segs):
    a = 2 * math.pi * j / segs
    x, z = math.cos(a), math.sin(a)
    v.append((ox + r_out * x, h, oz + r_out * z))
    v.append((ox + r_in * x, h, oz + r_in * z))
for j in range(segs):
    k = (j + 1) % segs
    o0, i0, o1, i1 = base + 2 * j, base + 2 * j + 1, base + 2 * k, base + 2 * k + 1
    faces.append(("ring", [(o0, None), (i0, None), (i1, None), (o1, None)]))

# The ball: radius 0.3 on the tile.
rings, bsegs = 32, 64
rb = 0.3
base, nbase = len(v), len(vn)
for i in range(rings + 1):
    th = math.pi * i / rings
    for j in range(bsegs):
        ph = 2 * math.pi * j / bsegs
        n = (math.sin(th) * math.cos(ph), math.cos(th), math.sin(th) * math.sin(ph))
        v.append((cx + rb * n[0], 0.002 + rb + rb * n[1], cz + rb * n[2]))
        vn.append(n)
at = lambda i, j: i * bsegs + j % bsegs
for i in range(rings):
    for j in range(bsegs):
        a, b, c, d = at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i + 1, j)
        if i > 0:
            faces.append(("ball", [(base + a, nbase + a), (base + b, nbase + b), (base + c, nbase + c)]))
        if i + 1 < rings:
            faces.append(("ball", [(base + a, nbase + a), (base + c, nbase + c), (base + d, nbase + d)]))

with open(os.path.join(here, "glossy-ring.obj"), "w") as f:
    f.write("# Written by make.py: a metal ring and a frosted ball on a table.\n")
    f.write("mtllib glossy-ring.mtl\n")
    for p in v:
        f.write("v %.6f %.6f %.6f\n" % p)
    for n in vn:
        f.write("vn %.6f %.6f %.6f\n" % n)
    current = None
    for mat, vs in faces:
        if mat != current:
            f.write("usemtl %s\n" % mat)
            current = mat
        f.write("f " + " ".join(("%d//%d" % (a + 1, b + 1)) if b is not None else str(a + 1) for a, b in vs) + "\n")

with open(os.path.join(here, "glossy-ring.mtl"), "w") as f:
    f.write("""# Written by make.py. glossy-ring.toml's [[material]] tables make the
# ring rough gold and the ball frosted glass.
newmtl table
Kd 0.55 0.45 0.35
newmtl tile
Kd 0.08 0.12 0.25
Ks 0.5 0.5 0.5
Ns 400
newmtl ring
illum 5
Ks 1 0.8 0.4
newmtl ball
illum 7
Ni 1.5
""")
