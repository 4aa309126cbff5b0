#!/usr/bin/env python3
"""Writes glossy-box.obj and glossy-box.mtl: a box open towards the camera
with a ceiling lamp, a rough metal sphere, a rough glass sphere and a
plastic floor (the scene of tests/glossy.rs, rough variant), for comparing
the photon mapper with the path tracer on glossy surfaces
(`simppm bench-quality --scenes scenes/glossy-box/glossy-box.toml`)."""
import math, os

here = os.path.dirname(os.path.abspath(__file__))
lines, nv, nn = [], 0, 0


def quad(v, mat):
    global nv
    for p in v:
        lines.append("v %g %g %g" % tuple(p))
    lines.append("usemtl " + mat)
    lines.append("f %d %d %d %d" % (nv + 1, nv + 2, nv + 3, nv + 4))
    nv += 4


def sphere(c, r, mat):
    global nv, nn
    rings, segs = 32, 64
    base, nbase = nv, nn
    for i in range(rings + 1):
        th = math.pi * i / rings
        for j in range(segs):
            ph = 2 * math.pi * j / segs
            n = (math.sin(th) * math.cos(ph), math.cos(th), math.sin(th) * math.sin(ph))
            lines.append("v %.6f %.6f %.6f" % (c[0] + r * n[0], c[1] + r * n[1], c[2] + r * n[2]))
            lines.append("vn %.6f %.6f %.6f" % n)
    nv += (rings + 1) * segs
    nn += (rings + 1) * segs
    lines.append("usemtl " + mat)
    at = lambda i, j: i * segs + j % segs
    for i in range(rings):
        for j in range(segs):
            a, b, c_, d = at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i + 1, j)
            tri = lambda x, y, z: "f %d//%d %d//%d %d//%d" % (
                base + x + 1, nbase + x + 1, base + y + 1, nbase + y + 1, base + z + 1, nbase + z + 1)
            if i > 0:
                lines.append(tri(a, b, c_))
            if i + 1 < rings:
                lines.append(tri(a, c_, d))


quad([[-1, -1, -1], [-1, -1, 1], [1, -1, 1], [1, -1, -1]], "floor")
quad([[-1, 1, -1], [1, 1, -1], [1, 1, 1], [-1, 1, 1]], "white")
quad([[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1]], "white")
quad([[-1, -1, -1], [-1, 1, -1], [-1, 1, 1], [-1, -1, 1]], "red")
quad([[1, -1, -1], [1, -1, 1], [1, 1, 1], [1, 1, -1]], "green")
quad([[-0.3, 0.99, -0.3], [0.3, 0.99, -0.3], [0.3, 0.99, 0.3], [-0.3, 0.99, 0.3]], "lamp")
sphere((-0.45, -0.6, -0.2), 0.4, "metal")
sphere((0.45, -0.6, 0.2), 0.4, "glass")
with open(os.path.join(here, "glossy-box.obj"), "w") as f:
    f.write("# Written by make.py.\nmtllib glossy-box.mtl\n" + "\n".join(lines) + "\n")
with open(os.path.join(here, "glossy-box.mtl"), "w") as f:
    f.write("""# Written by make.py: rough metal (Pr), rough glass (Pr), a plastic floor (Ks + Ns).
newmtl floor
Kd 0.5 0.5 0.5
Ks 0.5 0.5 0.5
Ns 100
newmtl white
Kd 0.7 0.7 0.7
newmtl red
Kd 0.6 0.1 0.1
newmtl green
Kd 0.1 0.6 0.1
newmtl lamp
Kd 0 0 0
Ke 15 15 15
newmtl metal
illum 5
Ks 0.9 0.7 0.3
Pr 0.3
newmtl glass
illum 7
Ni 1.5
Pr 0.3
""")
