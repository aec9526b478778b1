#!/usr/bin/env python3
"""Writes binpick's part library into tests/data/parts/: thirteen industrial parts as binary STL
(millimetres) and their manifest parts.yaml (size, true rotation group, kind).

Every mesh is closed (every edge shared by exactly two triangles in opposite directions), wound
counter-clockwise seen from outside, and translated so that the origin is the centroid of the
enclosed volume (helpers from make_meshes.py). Before a file is written the script checks that
the mesh is closed with a positive volume, that the rotation group written into the manifest
maps the vertex set onto itself (its generators), and that the group is not larger (rotations
by a fraction of the generator and 2-fold turns that are declared absent do not map it).
The output is deterministic: same bytes on every run. Pure Python 3, no numpy.

Usage:  python3 scripts/make_parts.py [outdir]      (default tests/data/parts)
"""

import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from make_meshes import (MeshBuilder, area, check_closed, cross, dot, sub,  # noqa: E402
                         volume_centroid, write_stl)

# ---- part dimensions (mm); tests/data/README.md lists the same numbers ----
RING_OD, RING_ID, RING_H, RING_SEG = 60.0, 40.0, 20.0, 64

# Stepped shaft along z: (diameter, length) from the bottom end up; the ends differ.
SHAFT_STEPS = ((20.0, 30.0), (30.0, 50.0), (24.0, 40.0))
SHAFT_SEG = 64

PIPE_OD, PIPE_ID, PIPE_L, PIPE_SEG = 40.0, 32.0, 160.0, 64   # written along x

HEX_AF, HEX_T, HEX_BORE, HEX_BORE_SEG = 30.0, 16.0, 20.0, 48  # across flats, thickness, bore

FLANGE_OD, FLANGE_T = 100.0, 12.0                 # disc
FLANGE_HUB_OD, FLANGE_HUB_H = 50.0, 10.0          # raised hub on the +z side only
FLANGE_BORE = 25.0                                # through disc and hub
FLANGE_BOLTS, FLANGE_BOLT_D, FLANGE_PCD = 4, 11.0, 75.0
FLANGE_SEG, FLANGE_HOLE_SEG = 64, 48

GEAR_TEETH, GEAR_MODULE, GEAR_WIDTH, GEAR_BORE = 18, 3.0, 12.0, 16.0
GEAR_TIP_HALF_DEG, GEAR_ROOT_HALF_DEG = 3.0, 7.0  # half angle of a tooth at tip and root
GEAR_BORE_SEG = 72                                # a multiple of the teeth
GEAR_TILT_X_DEG, GEAR_TILT_Y_DEG = 30.0, 20.0     # written rotated: 30 deg about x, then 20 about y

SQUARE_SIDE, SQUARE_T, SQUARE_HOLE, SQUARE_HOLE_SEG = 80.0, 6.0, 20.0, 48

PLATE_L, PLATE_W, PLATE_T = 100.0, 60.0, 8.0
PLATE_HOLES = ((-35.0, 0.0, 10.0), (35.0, 0.0, 10.0), (12.0, 16.0, 8.0))  # (x, y, diameter)
PLATE_HOLE_SEG = 48

WASHER_OD, WASHER_ID, WASHER_T, WASHER_SEG = 50.0, 22.0, 3.0, 64

ROD_L, ROD_D, ROD_SEG = 150.0, 10.0, 48           # written along y

CHANNEL_W, CHANNEL_H, CHANNEL_WALL, CHANNEL_L = 60.0, 40.0, 5.0, 120.0  # opens towards +z

TEE_MAIN_OD, TEE_MAIN_ID, TEE_MAIN_L = 40.0, 32.0, 120.0   # main tube along x
TEE_BRANCH_OD, TEE_BRANCH_ID = 30.0, 24.0                  # branch tube along +z
TEE_BRANCH_TOP = 60.0                                      # branch end above the main axis
TEE_SEG = 64            # main tube; the branch has 96 (four sides of a 24-cell patch)

COVER_L, COVER_W, COVER_CORNER_R = 120.0, 80.0, 16.0       # rounded rectangle footprint
COVER_EDGE_H, COVER_DOME_H = 8.0, 14.0                     # rim height, dome above the rim
COVER_APEX = (12.0, 6.0)                                   # dome apex, off the centre in x and y
COVER_ARC_SEG, COVER_RINGS = 12, 10

EPS = 1e-9


# ---------------------------------------------------------------- small vector helpers

def mat_vec(r, v):
    return tuple(r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2] for i in range(3))


def mat_mul(a, b):
    return tuple(tuple(sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3))
                 for i in range(3))


def rot_axis(axis, angle):
    """Rotation matrix about the unit `axis` by `angle` (Rodrigues)."""
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    t = 1.0 - c
    return ((t * x * x + c, t * x * y - s * z, t * x * z + s * y),
            (t * x * y + s * z, t * y * y + c, t * y * z - s * x),
            (t * x * z - s * y, t * y * z + s * x, t * z * z + c))


def det3(r):
    return dot(r[0], cross(r[1], r[2]))


IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def normalize(v):
    n = math.sqrt(dot(v, v))
    return tuple(c / n for c in v)


# ---------------------------------------------------------------- 2D polygons

def signed_area(loop):
    s = 0.0
    for i, p in enumerate(loop):
        q = loop[(i + 1) % len(loop)]
        s += p[0] * q[1] - q[0] * p[1]
    return 0.5 * s


def ccw(loop):
    return list(loop) if signed_area(loop) > 0 else list(reversed(loop))


def cw(loop):
    return list(reversed(ccw(loop)))


def orient(o, a, b):
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def circle(r, n, cx=0.0, cy=0.0):
    """n-gon on a circle, counter-clockwise, first vertex at angle 0 (on +x from the centre)."""
    return [(cx + r * math.cos(2.0 * math.pi * k / n), cy + r * math.sin(2.0 * math.pi * k / n))
            for k in range(n)]


def on_segment(p, a, b):
    """p on the closed segment a-b (collinear and inside its box)."""
    if abs(orient(a, b, p)) > EPS:
        return False
    return (min(a[0], b[0]) - EPS <= p[0] <= max(a[0], b[0]) + EPS and
            min(a[1], b[1]) - EPS <= p[1] <= max(a[1], b[1]) + EPS)


def segments_touch(p, q, a, b):
    """Closed segments p-q and a-b share a point."""
    d1, d2 = orient(a, b, p), orient(a, b, q)
    d3, d4 = orient(p, q, a), orient(p, q, b)
    if ((d1 > EPS and d2 < -EPS) or (d1 < -EPS and d2 > EPS)) and \
       ((d3 > EPS and d4 < -EPS) or (d3 < -EPS and d4 > EPS)):
        return True
    return (on_segment(p, a, b) or on_segment(q, a, b) or on_segment(a, p, q) or
            on_segment(b, p, q))


def bridge_ok(p, q, loops):
    """The segment p-q meets no edge of `loops` except at its own two end points."""
    for loop in loops:
        n = len(loop)
        for i in range(n):
            a, b = loop[i], loop[(i + 1) % n]
            ends = [e for e in (a, b) if e == p or e == q]
            if not ends:
                if segments_touch(p, q, a, b):
                    return False
                continue
            # An edge at an end point: only a collinear overlap counts.
            for e in (a, b):
                if e != p and e != q and on_segment(e, p, q):
                    return False
            if len(ends) == 1:
                other = b if ends[0] == a else a
                far = q if ends[0] == p else p
                if on_segment(far, ends[0], other) and far != other:
                    return False
    return True


def merge_holes(outer, holes):
    """One weakly simple polygon from a counter-clockwise outer loop and clockwise holes, each
    hole joined by a two-way bridge to the nearest vertex it can see (Eberly, "Triangulation by
    ear clipping", 2002, sec. 3, with the visible vertex found by testing bridges nearest
    first)."""
    poly = list(outer)
    pending = [list(h) for h in holes]
    while pending:
        hole = pending.pop(0)
        # A position that occurs twice (a bridge's end) has two sectors; joining the wrong one
        # would cross the polygon, so such vertices are not used again.
        seen = {}
        for p in poly:
            seen[p] = seen.get(p, 0) + 1
        cands = sorted(((p[0] - h[0]) ** 2 + (p[1] - h[1]) ** 2, i, j)
                       for i, p in enumerate(poly) if seen[p] == 1 for j, h in enumerate(hole))
        for _, i, j in cands:
            if bridge_ok(poly[i], hole[j], [poly, hole] + pending):
                poly = poly[:i + 1] + hole[j:] + hole[:j + 1] + poly[i:]
                break
        else:
            raise SystemExit("make_parts: no bridge from a hole to the outer loop")
    return poly


def point_in_triangle(p, a, b, c):
    """p in the closed counter-clockwise triangle a-b-c."""
    return orient(a, b, p) >= -EPS and orient(b, c, p) >= -EPS and orient(c, a, p) >= -EPS


def triangulate(outer, holes=()):
    """Ear clipping of a polygon with holes; returns counter-clockwise triangles of 2D points.
    Only reflex (or straight) vertices can lie inside a candidate ear, so only those are
    tested; duplicate bridge vertices at an ear's corners do not block it."""
    poly = merge_holes(ccw(outer), [cw(h) for h in holes])
    n = len(poly)
    prv = [(i - 1) % n for i in range(n)]
    nxt = [(i + 1) % n for i in range(n)]

    def convex(i):
        return orient(poly[prv[i]], poly[i], poly[nxt[i]]) > EPS

    reflex = set(i for i in range(n) if not convex(i))

    def ear(i):
        if i in reflex:
            return False
        a, b, c = poly[prv[i]], poly[i], poly[nxt[i]]
        for k in reflex:
            p = poly[k]
            if p == a or p == b or p == c:
                continue
            if point_in_triangle(p, a, b, c):
                return False
        return True

    tris = []
    remaining = n
    i = 0
    while remaining > 3:
        for _ in range(remaining):
            if ear(i):
                break
            i = nxt[i]
        else:
            raise SystemExit("make_parts: ear clipping found no ear")
        a, c = prv[i], nxt[i]
        tris.append((poly[a], poly[i], poly[c]))
        nxt[a], prv[c] = c, a
        reflex.discard(i)
        remaining -= 1
        for k in (a, c):
            if convex(k):
                reflex.discard(k)
            else:
                reflex.add(k)
        i = a
    a = i
    tris.append((poly[prv[a]], poly[a], poly[nxt[a]]))
    return tris


# ---------------------------------------------------------------- solids

def revolve(m, prof, seg):
    """Revolves a (r, z) profile, counter-clockwise in the r-z half plane, about z in `seg`
    steps (vertex at angle 0 on +x). Profile points with r = 0 become poles."""
    n = len(prof)

    def at(r, z, k):
        if r == 0.0:
            return (0.0, 0.0, z)
        a = 2.0 * math.pi * (k % seg) / seg
        return (r * math.cos(a), r * math.sin(a), z)

    for k in range(seg):
        for i in range(n):
            (ri, zi), (rj, zj) = prof[i], prof[(i + 1) % n]
            if ri == 0.0 and rj == 0.0:
                continue
            a, b = at(ri, zi, k), at(ri, zi, k + 1)
            c, d = at(rj, zj, k + 1), at(rj, zj, k)
            if ri == 0.0:
                m.tri(a, c, d)
            elif rj == 0.0:
                m.tri(a, b, c)
            else:
                m.quad(a, b, c, d)


def face(m, z, outer, holes, up):
    """Planar face at height z: `outer` minus `holes`, normal +z when `up`, else -z."""
    for a, b, c in triangulate(outer, holes):
        pa, pb, pc = (a[0], a[1], z), (b[0], b[1], z), (c[0], c[1], z)
        if up:
            m.tri(pa, pb, pc)
        else:
            m.tri(pa, pc, pb)


def wall(m, loop, z0, z1, hole=False):
    """Vertical wall along `loop` from z0 to z1, facing away from the material (the material is
    inside an outer loop and outside a hole)."""
    pts = cw(loop) if hole else ccw(loop)
    n = len(pts)
    for i in range(n):
        p, q = pts[i], pts[(i + 1) % n]
        m.quad((p[0], p[1], z0), (q[0], q[1], z0), (q[0], q[1], z1), (p[0], p[1], z1))


def prism(m, outer, holes, z0, z1):
    face(m, z0, outer, holes, up=False)
    face(m, z1, outer, holes, up=True)
    wall(m, outer, z0, z1)
    for h in holes:
        wall(m, h, z0, z1, hole=True)


def oriented_quad(m, a, b, c, d, outward):
    """Quad a-b-c-d (planar), wound so that its normal points along `outward`."""
    if dot(cross(sub(b, a), sub(c, a)), outward) > 0:
        m.quad(a, b, c, d)
    else:
        m.quad(d, c, b, a)


def transformed(m, r):
    """The mesh rotated by the proper rotation r."""
    if det3(r) <= 0:
        raise SystemExit("make_parts: not a proper rotation")
    out = MeshBuilder()
    out.vertices = [mat_vec(r, v) for v in m.vertices]
    out.triangles = list(m.triangles)
    return out


def flipped(m):
    """The same surface with every triangle reversed (normals turned round)."""
    out = MeshBuilder()
    out.vertices = list(m.vertices)
    out.index = dict(m.index)
    out.triangles = [(a, c, b) for a, b, c in m.triangles]
    return out


def append(dst, src):
    for a, b, c in src.triangles:
        dst.tri(src.vertices[a], src.vertices[b], src.vertices[c])


# ---------------------------------------------------------------- the parts
# Each returns the mesh in its own frame (centroid not yet at the origin) and its symmetry in
# that frame: main axis, order (0 continuous, N-fold, 1 none), flip, a 2-fold axis
# perpendicular to the main axis when flip, and for continuous parts the polygon's segments.

def ring():
    m = MeshBuilder()
    ri, ro = RING_ID / 2, RING_OD / 2
    revolve(m, [(ri, 0.0), (ro, 0.0), (ro, RING_H), (ri, RING_H)], RING_SEG)
    return m, dict(axis=(0, 0, 1), order=0, flip=True, flip_axis=(1, 0, 0), segments=RING_SEG)


def stepped_shaft():
    prof = [(0.0, 0.0)]
    z = 0.0
    for d, length in SHAFT_STEPS:
        prof.append((d / 2, z))
        z += length
        prof.append((d / 2, z))
    prof.append((0.0, z))
    m = MeshBuilder()
    revolve(m, prof, SHAFT_SEG)
    return m, dict(axis=(0, 0, 1), order=0, flip=False, segments=SHAFT_SEG)


def pipe():
    m = MeshBuilder()
    ri, ro = PIPE_ID / 2, PIPE_OD / 2
    revolve(m, [(ri, 0.0), (ro, 0.0), (ro, PIPE_L), (ri, PIPE_L)], PIPE_SEG)
    return m, dict(axis=(0, 0, 1), order=0, flip=True, flip_axis=(1, 0, 0), segments=PIPE_SEG)


def hex_nut():
    rc = HEX_AF / math.sqrt(3.0)                   # corner radius; corners at 0, 60, ... deg
    m = MeshBuilder()
    prism(m, circle(rc, 6), [circle(HEX_BORE / 2, HEX_BORE_SEG)], 0.0, HEX_T)
    return m, dict(axis=(0, 0, 1), order=6, flip=True, flip_axis=(1, 0, 0))


def flange4():
    ro, rh, rb = FLANGE_OD / 2, FLANGE_HUB_OD / 2, FLANGE_BORE / 2
    outer, hub, bore = circle(ro, FLANGE_SEG), circle(rh, FLANGE_SEG), circle(rb, FLANGE_HOLE_SEG)
    bolts = []
    for k in range(FLANGE_BOLTS):
        a = 2.0 * math.pi * (k + 0.5) / FLANGE_BOLTS   # between the axes: 45, 135, ... deg
        bolts.append(circle(FLANGE_BOLT_D / 2, FLANGE_HOLE_SEG,
                            FLANGE_PCD / 2 * math.cos(a), FLANGE_PCD / 2 * math.sin(a)))
    t, top = FLANGE_T, FLANGE_T + FLANGE_HUB_H
    m = MeshBuilder()
    face(m, 0.0, outer, [bore] + bolts, up=False)
    face(m, t, outer, [hub] + bolts, up=True)
    face(m, top, hub, [bore], up=True)
    wall(m, outer, 0.0, t)
    for b in bolts:
        wall(m, b, 0.0, t, hole=True)
    wall(m, hub, t, top)
    wall(m, bore, 0.0, top, hole=True)
    return m, dict(axis=(0, 0, 1), order=FLANGE_BOLTS, flip=False)


def gear_outline():
    """Trapezoidal teeth: per pitch the root middle, root corner, tip corner, tip middle, tip
    corner, root corner; tooth 0 centred on +x, straight flanks."""
    r_tip = GEAR_MODULE * (GEAR_TEETH + 2) / 2
    r_root = GEAR_MODULE * (GEAR_TEETH - 2.5) / 2
    pitch = 2.0 * math.pi / GEAR_TEETH
    at, ar = math.radians(GEAR_TIP_HALF_DEG), math.radians(GEAR_ROOT_HALF_DEG)
    pts = []
    for i in range(GEAR_TEETH):
        c = i * pitch
        for da, r in ((-pitch / 2, r_root), (-ar, r_root), (-at, r_tip), (0.0, r_tip),
                      (at, r_tip), (ar, r_root)):
            pts.append((r * math.cos(c + da), r * math.sin(c + da)))
    return pts


def gear():
    m = MeshBuilder()
    prism(m, gear_outline(), [circle(GEAR_BORE / 2, GEAR_BORE_SEG)], 0.0, GEAR_WIDTH)
    return m, dict(axis=(0, 0, 1), order=GEAR_TEETH, flip=True, flip_axis=(1, 0, 0))


def square_plate():
    h = SQUARE_SIDE / 2
    m = MeshBuilder()
    prism(m, [(-h, -h), (h, -h), (h, h), (-h, h)], [circle(SQUARE_HOLE / 2, SQUARE_HOLE_SEG)],
          0.0, SQUARE_T)
    return m, dict(axis=(0, 0, 1), order=4, flip=True, flip_axis=(1, 0, 0))


def plate_offset_hole():
    hx, hy = PLATE_L / 2, PLATE_W / 2
    holes = [circle(d / 2, PLATE_HOLE_SEG, x, y) for x, y, d in PLATE_HOLES]
    m = MeshBuilder()
    prism(m, [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)], holes, 0.0, PLATE_T)
    return m, dict(axis=(0, 0, 0), order=1, flip=False)


def washer():
    m = MeshBuilder()
    ri, ro = WASHER_ID / 2, WASHER_OD / 2
    revolve(m, [(ri, 0.0), (ro, 0.0), (ro, WASHER_T), (ri, WASHER_T)], WASHER_SEG)
    return m, dict(axis=(0, 0, 1), order=0, flip=True, flip_axis=(1, 0, 0), segments=WASHER_SEG)


def rod():
    m = MeshBuilder()
    r = ROD_D / 2
    revolve(m, [(0.0, 0.0), (r, 0.0), (r, ROD_L), (0.0, ROD_L)], ROD_SEG)
    return m, dict(axis=(0, 0, 1), order=0, flip=True, flip_axis=(1, 0, 0), segments=ROD_SEG)


def u_channel():
    """U profile in the x-z plane (opening towards +z), extruded along y."""
    w, h, t = CHANNEL_W / 2, CHANNEL_H, CHANNEL_WALL
    prof = [(-w, 0.0), (w, 0.0), (w, h), (w - t, h), (w - t, t), (-(w - t), t), (-(w - t), h),
            (-w, h)]
    m = MeshBuilder()
    prism(m, prof, [], -CHANNEL_L / 2, CHANNEL_L / 2)   # profile in (x, y), extruded along z
    # (x, y, z) -> (x, -z, y): the profile's y becomes z, the extrusion runs along y.
    m = transformed(m, ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0)))
    return m, dict(axis=(0, 0, 1), order=2, flip=False)


def tee_surface(r_main, r_branch, half_len, top):
    """One side of the pipe T's wall: the cylinder of radius r_main about x, |x| <= half_len,
    with the saddle-shaped opening where the cylinder of radius r_branch about z leaves it at
    +z, and that branch cylinder from the saddle up to z = top. Normals point away from the
    axes (the outer skin; the bore is the same surface flipped).

    The main cylinder is a grid over (x, theta), theta_j = 2 pi j / TEE_SEG. Around the opening
    a patch of m x m grid cells (theta from 1/16 to 7/16 of a turn, |x| <= 1.2 r_main) is
    replaced by four rings of quads that blend, in the patch's (u, v) square, from the saddle
    curve (96 points, one per branch segment) out to the patch border (its 4 m grid vertices).
    The saddle points are exact: (r_b cos phi, r_b sin phi, sqrt(r_main^2 - r_b^2 sin^2 phi))."""
    m_cells = TEE_SEG * 3 // 8            # 24 cells of theta inside the patch
    j_lo = (TEE_SEG - 2 * m_cells) // 4  # 4: the patch is centred on theta = 90 deg (+z)
    j_hi = j_lo + m_cells
    x_half = 1.2 * r_main
    theta_half = math.pi * m_cells / TEE_SEG
    n_branch = 4 * m_cells

    # x stations: the patch's m + 1, and about every 10 mm out to the ends (symmetric).
    xs_patch = [x_half * (-1.0 + 2.0 * k / m_cells) for k in range(m_cells + 1)]
    n_out = max(1, math.ceil((half_len - x_half) / 10.0))
    xs_right = [x_half + (half_len - x_half) * k / n_out for k in range(1, n_out + 1)]
    xs = [-x for x in reversed(xs_right)] + xs_patch + xs_right
    ip_lo, ip_hi = n_out, n_out + m_cells     # patch x range in xs

    def grid(ix, j):
        t = 2.0 * math.pi * (j % TEE_SEG) / TEE_SEG
        return (xs[ix], r_main * math.cos(t), r_main * math.sin(t))

    m = MeshBuilder()
    for ix in range(len(xs) - 1):
        for j in range(TEE_SEG):
            if ip_lo <= ix < ip_hi and j_lo <= j < j_hi:
                continue
            m.quad(grid(ix, j), grid(ix, j + 1), grid(ix + 1, j + 1), grid(ix + 1, j))

    # The patch border, counter-clockwise in (u, v) = (x / x_half, (90 deg - theta) /
    # theta_half), from (1, 0): (iu, iv) grid steps, theta index j = j_hi - iv.
    border = []
    iu, iv = m_cells, m_cells // 2
    for dirs, steps in (((0, 1), m_cells // 2), ((-1, 0), m_cells), ((0, -1), m_cells),
                        ((1, 0), m_cells), ((0, 1), m_cells // 2)):
        for _ in range(steps):
            border.append((iu, iv))
            iu, iv = iu + dirs[0], iv + dirs[1]
    border_3d = [grid(ip_lo + a, j_hi - b) for a, b in border]
    border_uv = [(-1.0 + 2.0 * a / m_cells, -1.0 + 2.0 * b / m_cells) for a, b in border]

    saddle_3d, saddle_uv = [], []
    for k in range(n_branch):
        phi = 2.0 * math.pi * k / n_branch
        x, y = r_branch * math.cos(phi), r_branch * math.sin(phi)
        z = math.sqrt(r_main * r_main - y * y)
        saddle_3d.append((x, y, z))
        saddle_uv.append((x / x_half, (0.5 * math.pi - math.atan2(z, y)) / theta_half))

    bands = 4
    loops = [saddle_3d]
    for b in range(1, bands):
        f = b / bands
        loop = []
        for (u0, v0), (u1, v1) in zip(saddle_uv, border_uv):
            u, v = u0 + f * (u1 - u0), v0 + f * (v1 - v0)
            t = 0.5 * math.pi - v * theta_half
            loop.append((u * x_half, r_main * math.cos(t), r_main * math.sin(t)))
        loops.append(loop)
    loops.append(border_3d)
    for inner, outer in zip(loops, loops[1:]):
        for k in range(n_branch):
            k1 = (k + 1) % n_branch
            # counter-clockwise in (u, v) is outward on the cylinder (v runs against theta)
            m.quad(inner[k], outer[k], outer[k1], inner[k1])

    # The branch wall, in rungs from the saddle to the top.
    levels = max(1, math.ceil((top - r_main) / 8.0))
    for k in range(n_branch):
        k1 = (k + 1) % n_branch
        col = []
        for p in (saddle_3d[k], saddle_3d[k1]):
            col.append([p] + [(p[0], p[1], p[2] + (top - p[2]) * s / levels)
                              for s in range(1, levels)] + [(p[0], p[1], top)])
        for s in range(levels):
            m.quad(col[0][s], col[1][s], col[1][s + 1], col[0][s + 1])
    rings = {
        "main_plus": [grid(len(xs) - 1, j) for j in range(TEE_SEG)],
        "main_minus": [grid(0, j) for j in range(TEE_SEG)],
        "branch_top": [(p[0], p[1], top) for p in saddle_3d],
    }
    return m, rings


def t_fitting():
    """Pipe T: the union of two tubes minus the union of their bores, the branch smaller than
    the main tube so both intersection curves are closed saddles. The bore surfaces are the
    outer ones scaled (the inner-to-outer radius ratios are equal), so the main tube's outer
    and inner grids share their angles and the end rings join with quads."""
    ro, ri = TEE_MAIN_OD / 2, TEE_MAIN_ID / 2
    rbo, rbi = TEE_BRANCH_OD / 2, TEE_BRANCH_ID / 2
    if abs(rbo / ro - rbi / ri) > 1e-12 or not rbo < ro:
        raise SystemExit("make_parts: t_fitting needs OD_b/OD = ID_b/ID and OD_b < OD")
    outer, ro_rings = tee_surface(ro, rbo, TEE_MAIN_L / 2, TEE_BRANCH_TOP)
    inner, ri_rings = tee_surface(ri, rbi, TEE_MAIN_L / 2, TEE_BRANCH_TOP)
    m = MeshBuilder()
    append(m, outer)
    append(m, flipped(inner))
    for key, normal in (("main_plus", (1, 0, 0)), ("main_minus", (-1, 0, 0)),
                        ("branch_top", (0, 0, 1))):
        a, b = ro_rings[key], ri_rings[key]
        n = len(a)
        for k in range(n):
            k1 = (k + 1) % n
            oriented_quad(m, a[k], a[k1], b[k1], b[k], normal)
    return m, dict(axis=(0, 0, 1), order=2, flip=False)


def rounded_rect(length, width, r, arc_seg, step):
    """Counter-clockwise rounded rectangle centred at the origin; straight sides in pieces of
    about `step` mm."""
    hx, hy = length / 2 - r, width / 2 - r
    pts = []
    corners = ((hx, hy, 0.0), (-hx, hy, 0.5 * math.pi), (-hx, -hy, math.pi),
               (hx, -hy, 1.5 * math.pi))
    for i, (cx, cy, a0) in enumerate(corners):
        for k in range(arc_seg):
            a = a0 + 0.5 * math.pi * k / arc_seg
            pts.append((cx + r * math.cos(a), cy + r * math.sin(a)))
        # straight side from this arc's end to the next arc's start
        a1 = a0 + 0.5 * math.pi
        p0 = (cx + r * math.cos(a1), cy + r * math.sin(a1))
        nx, ny, _ = corners[(i + 1) % 4]
        p1 = (nx + r * math.cos(a1), ny + r * math.sin(a1))
        n = max(1, round(math.hypot(p1[0] - p0[0], p1[1] - p0[1]) / step))
        for k in range(n):
            pts.append((p0[0] + (p1[0] - p0[0]) * k / n, p0[1] + (p1[1] - p0[1]) * k / n))
    return pts


def cover():
    """Solid cover: a rounded-rectangle rim, flat underside, and a dome whose apex sits off the
    centre. The top is a height field over rings that shrink the rim towards the apex: ring i
    of n has scale s = sin(a) and height rim + dome cos(a), a = 90 deg i / n (a quarter
    ellipse from the apex down to the rim)."""
    rim = rounded_rect(COVER_L, COVER_W, COVER_CORNER_R, COVER_ARC_SEG, 8.0)
    cx, cy = COVER_APEX
    n = len(rim)
    m = MeshBuilder()
    wall(m, rim, 0.0, COVER_EDGE_H)
    for k in range(n):                              # underside: fan from below the apex
        p, q = rim[k], rim[(k + 1) % n]
        m.tri((cx, cy, 0.0), (q[0], q[1], 0.0), (p[0], p[1], 0.0))
    rings = []
    for i in range(1, COVER_RINGS + 1):
        a = 0.5 * math.pi * i / COVER_RINGS
        s, z = math.sin(a), COVER_EDGE_H + COVER_DOME_H * math.cos(a)
        if i == COVER_RINGS:
            rings.append([(p[0], p[1], COVER_EDGE_H) for p in rim])
        else:
            rings.append([(cx + s * (p[0] - cx), cy + s * (p[1] - cy), z) for p in rim])
    apex = (cx, cy, COVER_EDGE_H + COVER_DOME_H)
    for k in range(n):
        m.tri(apex, rings[0][k], rings[0][(k + 1) % n])
    for a, b in zip(rings, rings[1:]):
        for k in range(n):
            k1 = (k + 1) % n
            m.quad(a[k], b[k], b[k1], a[k1])
    return m, dict(axis=(0, 0, 0), order=1, flip=False)


GEAR_ROTATION = mat_mul(rot_axis((0.0, 1.0, 0.0), math.radians(GEAR_TILT_Y_DEG)),
                        rot_axis((1.0, 0.0, 0.0), math.radians(GEAR_TILT_X_DEG)))
Z_TO_X = ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (-1.0, 0.0, 0.0))   # 90 deg about y
Z_TO_Y = ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, -1.0, 0.0))   # -90 deg about x

# name, builder, rotation applied before writing, kind (tests/data/README.md has the table)
PARTS = (
    ("ring", ring, IDENTITY, "continuous"),
    ("stepped_shaft", stepped_shaft, IDENTITY, "continuous"),
    ("pipe", pipe, Z_TO_X, "continuous"),
    ("hex_nut", hex_nut, IDENTITY, "discrete"),
    ("flange4", flange4, IDENTITY, "discrete"),
    ("gear", gear, GEAR_ROTATION, "discrete"),
    ("square_plate", square_plate, IDENTITY, "discrete"),
    ("plate_offset_hole", plate_offset_hole, IDENTITY, "near"),
    ("washer", washer, IDENTITY, "continuous"),
    ("rod", rod, Z_TO_Y, "continuous"),
    ("u_channel", u_channel, IDENTITY, "discrete"),
    ("t_fitting", t_fitting, IDENTITY, "discrete"),
    ("cover", cover, IDENTITY, "none"),
)


# ---------------------------------------------------------------- checks

class VertexSet:
    """Vertices hashed on a grid of `cell` mm, for 'is there a vertex within tol of p'."""

    def __init__(self, vertices, cell):
        self.cell = cell
        self.cells = {}
        for v in vertices:
            self.cells.setdefault(self.key(v), []).append(v)

    def key(self, p):
        return tuple(math.floor(c / self.cell) for c in p)

    def near(self, p, tol):
        k = self.key(p)
        span = int(math.ceil(tol / self.cell))
        for dx in range(-span, span + 1):
            for dy in range(-span, span + 1):
                for dz in range(-span, span + 1):
                    for v in self.cells.get((k[0] + dx, k[1] + dy, k[2] + dz), ()):
                        d = sub(v, p)
                        if dot(d, d) <= tol * tol:
                            return True
        return False


def maps_onto_itself(vertices, vset, r, tol):
    return all(vset.near(mat_vec(r, v), tol) for v in vertices)


def perpendicular(a):
    """A unit vector perpendicular to a."""
    b = (1.0, 0.0, 0.0) if abs(a[0]) < 0.9 else (0.0, 1.0, 0.0)
    return normalize(cross(a, b))


def check_group(name, m, sym, axes):
    """The declared group's generators map the vertices onto themselves (within 1e-6 mm), and
    the group is not larger than declared: turns by 1/k of the generator (k = 2..5) and the
    2-fold turns declared absent move some vertex by more than 0.01 mm off every vertex."""
    v = m.vertices
    fine, coarse = VertexSet(v, 1e-4), VertexSet(v, 1e-2)
    yes, no = 1e-6, 1e-2

    def holds(axis, angle, tol):
        return maps_onto_itself(v, fine if tol < 1e-4 else coarse, rot_axis(axis, angle), tol)

    axis, order = sym["axis"], sym["order"]
    if order == 0:
        step = 2.0 * math.pi / sym["segments"]
        if not holds(axis, step, yes):
            raise SystemExit(f"{name}: not symmetric under 1/{sym['segments']} turn")
    elif order >= 2:
        if not holds(axis, 2.0 * math.pi / order, yes):
            raise SystemExit(f"{name}: not {order}-fold")
    candidates = [axis] if order >= 2 else (list(axes) if order == 1 else [])
    base = order if order >= 2 else 1
    for a in candidates:
        for k in range(2, 6):
            if holds(a, 2.0 * math.pi / (base * k), no):
                raise SystemExit(f"{name}: also {base * k}-fold about {a}: group too small")
    if sym["flip"]:
        if not holds(sym["flip_axis"], math.pi, yes):
            raise SystemExit(f"{name}: no 2-fold about {sym['flip_axis']}")
    elif order != 1:
        p = perpendicular(axis)
        q = cross(axis, p)
        for i in range(72):                          # every 2.5 deg
            t = math.pi * i / 72
            d = tuple(math.cos(t) * p[c] + math.sin(t) * q[c] for c in range(3))
            if holds(d, math.pi, no):
                raise SystemExit(f"{name}: has a 2-fold about {d}: flip should be true")


def extents(m, axes):
    out = []
    for a in axes:
        s = [dot(v, a) for v in m.vertices]
        out.append(max(s) - min(s))
    return out


def fmt(x, digits=6):
    s = f"{x:.{digits}f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def vec(v, digits=6):
    return "[" + ", ".join(fmt(c, digits) for c in v) + "]"


def build(name, builder, rot):
    m, sym = builder()
    check_closed(m, name)
    _, c = volume_centroid(m.vertices, m.triangles)
    local = MeshBuilder()
    local.vertices = [sub(p, c) for p in m.vertices]
    local.triangles = list(m.triangles)
    m = transformed(local, rot)
    _, c = volume_centroid(m.vertices, m.triangles)  # the rotation moves it by rounding only
    m.vertices = [sub(p, c) for p in m.vertices]
    check_closed(m, name)
    axes = [mat_vec(rot, e) for e in IDENTITY]       # the part's own axes in the file frame
    sym = dict(sym)
    sym["axis"] = mat_vec(rot, sym["axis"]) if any(sym["axis"]) else (0.0, 0.0, 0.0)
    if sym["flip"]:
        sym["flip_axis"] = mat_vec(rot, sym["flip_axis"])
    check_group(name, m, sym, axes)
    return m, sym, axes


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(here, "..", "tests", "data", "parts")
    os.makedirs(out, exist_ok=True)
    manifest = [
        "# one entry per part (written by scripts/make_parts.py; see tests/data/README.md)",
        "# size_mm: extents along the part's own axes (`axes`, rows, in the file's frame),",
        "#   largest first. symmetry: the true proper rotation group: `axis` the main axis",
        "#   (unit, file frame; [0, 0, 0] when none), `order` 0 continuous about it, N >= 1",
        "#   N-fold (1: none), `flip` also 2-fold turns about axes perpendicular to it, one",
        "#   of them `flip_axis`; `segments`: the polygon a continuous part is made of (the",
        "#   mesh itself is exactly 1/segments-turn symmetric).",
        "parts:"]
    total = 0
    for name, builder, rot, kind in PARTS:
        m, sym, axes = build(name, builder, rot)
        if len(m.triangles) >= 20000:
            raise SystemExit(f"{name}: {len(m.triangles)} triangles, the limit is 20000")
        path = os.path.join(out, name + ".stl")
        write_stl(m, path, name)
        total += os.path.getsize(path)
        vol, c = volume_centroid(m.vertices, m.triangles)
        size = sorted(extents(m, axes), reverse=True)
        manifest += [f"  - name: {name}",
                     f"    file: {name}.stl",
                     f"    size_mm: {vec(size, 2)}",
                     f"    axes: [{', '.join(vec(a) for a in axes)}]",
                     "    symmetry:",
                     f"      axis: {vec(sym['axis'])}",
                     f"      order: {sym['order']}",
                     f"      flip: {'true' if sym['flip'] else 'false'}"]
        if sym["flip"]:
            manifest.append(f"      flip_axis: {vec(sym['flip_axis'])}")
        if sym["order"] == 0:
            manifest.append(f"      segments: {sym['segments']}")
        manifest.append(f"    kind: {kind}")
        print(f"{path}: {len(m.triangles)} triangles, {len(m.vertices)} vertices, size "
              f"{' x '.join(fmt(s, 2) for s in size)} mm, area {area(m):.1f} mm^2, volume "
              f"{vol:.1f} mm^3, residual centroid {max(abs(x) for x in c):.1e}")
    with open(os.path.join(out, "parts.yaml"), "w", newline="\n") as f:
        f.write("\n".join(manifest) + "\n")
    print(f"{len(PARTS)} parts, {total} bytes of STL")


if __name__ == "__main__":
    main()
