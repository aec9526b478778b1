#!/usr/bin/env python3
"""Writes the two test part meshes of binpick into tests/data/ (binary STL, millimetres).

  bracket.stl  L-shaped bracket: an L profile in the x-z plane extruded 30 mm along y.
  bushing.stl  flanged bushing: a profile revolved about the z axis in SEGMENTS steps.

Both meshes are closed (every edge shared by exactly two triangles with opposite directions),
wound counter-clockwise seen from outside (outward normals), and translated so that the origin
is the centroid of the enclosed volume (computed from the mesh itself, see volume_centroid()).
Pure Python 3, no numpy, so it runs anywhere. Usage:  python3 scripts/make_meshes.py [outdir]
"""

import math
import os
import struct
import sys

# ---- part dimensions (mm); tests/test_mesh.cpp recomputes areas from the same numbers ----
BRACKET_LONG = 60.0    # horizontal arm length along x
BRACKET_SHORT = 40.0   # vertical arm height along z
BRACKET_WIDTH = 30.0   # extrusion along y
BRACKET_THICK = 8.0    # plate thickness

FLANGE_R = 25.0        # flange diameter 50
FLANGE_H = 8.0
BODY_R = 15.0          # body diameter 30
BODY_H = 30.0          # body length above the flange (total height 38)
BORE_R = 8.0           # bore diameter 16, through
SEGMENTS = 64


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


class MeshBuilder:
    """Indexed triangle mesh; shared vertices so watertightness can be checked by edges."""

    def __init__(self):
        self.vertices = []
        self.index = {}
        self.triangles = []

    def vertex(self, p):
        # Round the key so vertices computed twice by trig land on the same index.
        key = tuple(round(c, 9) for c in p)
        if key not in self.index:
            self.index[key] = len(self.vertices)
            self.vertices.append(tuple(float(c) for c in p))
        return self.index[key]

    def tri(self, a, b, c):
        self.triangles.append((self.vertex(a), self.vertex(b), self.vertex(c)))

    def quad(self, a, b, c, d):
        """Quad a-b-c-d, counter-clockwise seen from outside."""
        self.tri(a, b, c)
        self.tri(a, c, d)


def volume_centroid(vertices, triangles):
    """Volume and centroid of a closed, outward-wound mesh: sum of signed tetrahedra
    (origin, a, b, c), volume a.(b x c)/6, centroid (a+b+c)/4 (divergence theorem; e.g. Zhang &
    Chen 2001, "Efficient feature extraction for 2D/3D objects in mesh representation")."""
    vol = 0.0
    cx = cy = cz = 0.0
    for i, j, k in triangles:
        a, b, c = vertices[i], vertices[j], vertices[k]
        v = dot(a, cross(b, c)) / 6.0
        vol += v
        cx += v * (a[0] + b[0] + c[0]) / 4.0
        cy += v * (a[1] + b[1] + c[1]) / 4.0
        cz += v * (a[2] + b[2] + c[2]) / 4.0
    return vol, (cx / vol, cy / vol, cz / vol)


def check_closed(mesh, name):
    """Every directed edge exactly once and its reverse exactly once: closed and consistently
    oriented; a positive volume then means outward normals."""
    edges = {}
    for t in mesh.triangles:
        for e in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
            edges[e] = edges.get(e, 0) + 1
    for (a, b), n in edges.items():
        if n != 1 or edges.get((b, a), 0) != 1:
            raise SystemExit(f"{name}: edge {a}-{b} used {n} times, reverse "
                             f"{edges.get((b, a), 0)} times: not watertight")
    for t in mesh.triangles:
        a, b, c = (mesh.vertices[i] for i in t)
        if dot(cross(sub(b, a), sub(c, a)), cross(sub(b, a), sub(c, a))) <= 0:
            raise SystemExit(f"{name}: degenerate triangle {t}")
    vol, _ = volume_centroid(mesh.vertices, mesh.triangles)
    if vol <= 0:
        raise SystemExit(f"{name}: negative volume {vol}: normals point inwards")


def bracket():
    """L profile in x-z (counter-clockwise seen from -y, i.e. from outside the y=0 cap):
    horizontal arm [0,LONG]x[0,THICK], vertical arm [0,THICK]x[0,SHORT], extruded y in [0,W]."""
    L, S, W, T = BRACKET_LONG, BRACKET_SHORT, BRACKET_WIDTH, BRACKET_THICK
    prof = [(0.0, 0.0), (L, 0.0), (L, T), (T, T), (T, S), (0.0, S)]
    m = MeshBuilder()
    # Cap at y=0 (outward normal -y): seen from -y with x to the right and z up, the profile is
    # counter-clockwise, so it is used as listed; the y=W cap is reversed. The profile is not
    # convex; it is split into two convex quads along the diagonal prof[0]-prof[3].
    def p0(i):
        return (prof[i][0], 0.0, prof[i][1])

    def p1(i):
        return (prof[i][0], W, prof[i][1])

    # pieces: horizontal arm quad 0,1,2,3 ; vertical arm quad 0,3,4,5
    for q in ((0, 1, 2, 3), (0, 3, 4, 5)):
        m.quad(*(p0(i) for i in q))                 # y = 0 cap
        m.quad(*(p1(i) for i in reversed(q)))       # y = W cap, reversed winding
    # Side walls: for each profile edge i->i+1 the quad lies in the plane containing the edge and y.
    n = len(prof)
    for i in range(n):
        j = (i + 1) % n
        m.quad(p0(i), p1(i), p1(j), p0(j))
    # The cap quads share vertex (THICK,0,THICK)=prof[3] along the split diagonal 0-3, and the
    # side wall of edge 2-3 and 3-4 meet there too, so the mesh stays closed without T-junctions.
    return m


def bushing():
    """Profile (r, z) counter-clockwise in the r-z half plane, revolved about z."""
    prof = [(BORE_R, 0.0), (FLANGE_R, 0.0), (FLANGE_R, FLANGE_H), (BODY_R, FLANGE_H),
            (BODY_R, FLANGE_H + BODY_H), (BORE_R, FLANGE_H + BODY_H)]
    m = MeshBuilder()
    n = len(prof)
    for s in range(SEGMENTS):
        a0 = 2.0 * math.pi * s / SEGMENTS
        a1 = 2.0 * math.pi * (s + 1) / SEGMENTS
        c0, s0, c1, s1 = math.cos(a0), math.sin(a0), math.cos(a1), math.sin(a1)
        for i in range(n):
            j = (i + 1) % n
            (ri, zi), (rj, zj) = prof[i], prof[j]
            # Profile edge i->j swept from angle a0 to a1. The profile runs counter-clockwise in
            # the (r, z) half plane, so the solid lies to the left of i->j and the order
            # (i@a0, i@a1, j@a1, j@a0) is counter-clockwise seen from outside (check_closed()
            # confirms it: positive volume). Edges on the bore/flange annuli give flat rings.
            m.quad((ri * c0, ri * s0, zi), (ri * c1, ri * s1, zi),
                   (rj * c1, rj * s1, zj), (rj * c0, rj * s0, zj))
    return m


def centered(m):
    _, c = volume_centroid(m.vertices, m.triangles)
    out = MeshBuilder()
    out.vertices = [sub(v, c) for v in m.vertices]
    out.triangles = list(m.triangles)
    return out, c


def write_stl(m, path, name):
    with open(path, "wb") as f:
        header = f"binpick {name} mm, origin at volume centroid".encode()[:80]
        f.write(header.ljust(80, b" "))
        f.write(struct.pack("<I", len(m.triangles)))
        for i, j, k in m.triangles:
            a, b, c = m.vertices[i], m.vertices[j], m.vertices[k]
            nrm = cross(sub(b, a), sub(c, a))
            ln = math.sqrt(dot(nrm, nrm))
            f.write(struct.pack("<3f", *(x / ln for x in nrm)))
            for v in (a, b, c):
                f.write(struct.pack("<3f", *v))
            f.write(struct.pack("<H", 0))


def area(m):
    total = 0.0
    for i, j, k in m.triangles:
        a, b, c = m.vertices[i], m.vertices[j], m.vertices[k]
        nrm = cross(sub(b, a), sub(c, a))
        total += 0.5 * math.sqrt(dot(nrm, nrm))
    return total


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(here, "..", "tests", "data")
    os.makedirs(out, exist_ok=True)
    for name, build in (("bracket", bracket), ("bushing", bushing)):
        m = build()
        check_closed(m, name)
        m, c = centered(m)
        check_closed(m, name)
        vol, c2 = volume_centroid(m.vertices, m.triangles)
        lo = [min(v[k] for v in m.vertices) for k in range(3)]
        hi = [max(v[k] for v in m.vertices) for k in range(3)]
        path = os.path.join(out, name + ".stl")
        write_stl(m, path, name)
        print(f"{path}: {len(m.triangles)} triangles, {len(m.vertices)} vertices, "
              f"area {area(m):.3f} mm^2, volume {vol:.3f} mm^3, shifted by "
              f"-({c[0]:.4f}, {c[1]:.4f}, {c[2]:.4f}), bbox "
              f"[{lo[0]:.4f} {lo[1]:.4f} {lo[2]:.4f}]..[{hi[0]:.4f} {hi[1]:.4f} {hi[2]:.4f}], "
              f"residual centroid {max(abs(x) for x in c2):.2e}")


if __name__ == "__main__":
    main()
