#!/usr/bin/env python3
"""Render the demo's built-in example: a textured, non-planar synthetic scene.

A ground, two walls and several boxes at different depths, each face with its
own procedural "dead leaves" texture (random overlapping discs and rectangles
over multi-scale noise: rich in corners and blobs, good for SIFT), rendered by
ray casting with supersampling from a camera path whose rotation axes vary
(azimuth, elevation and roll all change, so the motion is not critical for
self-calibration). The camera is known and deliberately unlike COLMAP's default
guess: narrow field of view and a visibly off-centre principal point.

Writes, in the layout of ../shared/data (see its README):
  OUT/images/NNNN.jpg
  OUT/K.txt                       the true 3x3 calibration matrix
  OUT/gt_cameras/NNNN.jpg.camera  K (3 lines), distortion (3 zeros), R (3 lines,
                                  columns = camera axes in world), C, width height

Usage: render_demo_scene.py --output_path OUT [--num_views 12] [--width 640]
       [--height 480] [--seed 0] [--focal 1150] [--aspect 1] [--skew 0]
       [--pp_offset 44 -36] [--azimuth_sweep 100] [--orbit WOBBLE] [--k1 0]
(--focal .. --pp_offset, --k1: another camera than the demo's, e.g. to check
that nothing is tuned to it; --azimuth_sweep: the path's azimuth range in
degrees; --orbit W: a level orbit whose elevation and roll oscillate by W
degrees, at W = 0 planar motion, which self-calibration cannot resolve. The gt_cameras files' distortion line holds k1.)
"""

import argparse
import multiprocessing
import os

import numpy as np
from PIL import Image, ImageDraw, ImageFilter

# The demo camera: narrow field of view (about 31 x 24 degrees at 640 x 480)
# and a principal point off the image centre by (+44, -36) pixels.
FOCAL = 1150.0
ASPECT = 1.0
SKEW = 0.0
PP_OFFSET = (44.0, -36.0)


def dead_leaves_texture(rng, size=768, shapes=420, rmin=0.008, rmax=0.07):
    """An RGB texture: multi-scale noise under random overlapping shapes whose
    radii are in [rmin, rmax] times the texture size."""
    base = np.zeros((size, size, 3), np.float32)
    for cells in (4, 16, 64):
        grid = rng.uniform(0, 1, (cells, cells, 3)).astype(np.float32)
        img = Image.fromarray((grid * 255).astype(np.uint8)).resize((size, size), Image.BICUBIC)
        base += np.asarray(img, np.float32) / 3.0
    img = Image.fromarray(np.clip(base, 0, 255).astype(np.uint8))
    draw = ImageDraw.Draw(img)
    for _ in range(shapes):
        r = max(2, int(size * rng.uniform(rmin, rmax)))
        x, y = rng.integers(0, size, 2)
        color = tuple(int(c) for c in rng.integers(0, 256, 3))
        if rng.uniform() < 0.5:
            draw.ellipse([x - r, y - r, x + r, y + r], fill=color)
        else:
            draw.rectangle([x - r, y - r // 2, x + r, y + r // 2], fill=color)
    return np.asarray(img.filter(ImageFilter.GaussianBlur(0.6)), np.float32) / 255.0


class Face:
    """A textured rectangle o + u a + v b, u, v in [0, 1]."""

    def __init__(self, o, a, b, texture, shade):
        self.o = np.asarray(o, np.float64)
        self.a = np.asarray(a, np.float64)
        self.b = np.asarray(b, np.float64)
        self.n = np.cross(self.a, self.b)
        self.n /= np.linalg.norm(self.n)
        self.texture = texture
        self.shade = shade


def box_faces(rng, center, size, light):
    cx, cy, cz = center
    sx, sy, sz = size
    x0, x1 = cx - sx / 2, cx + sx / 2
    y0, y1 = cy - sy / 2, cy + sy / 2
    z0, z1 = cz, cz + sz
    quads = [
        ((x0, y0, z1), (sx, 0, 0), (0, sy, 0)),  # top
        ((x0, y0, z0), (sx, 0, 0), (0, 0, sz)),  # -y
        ((x1, y1, z0), (-sx, 0, 0), (0, 0, sz)),  # +y
        ((x0, y1, z0), (0, -sy, 0), (0, 0, sz)),  # -x
        ((x1, y0, z0), (0, sy, 0), (0, 0, sz)),  # +x
    ]
    faces = []
    for o, a, b in quads:
        n = np.cross(a, b)
        n = n / np.linalg.norm(n)
        faces.append(Face(o, a, b, dead_leaves_texture(rng), 0.55 + 0.45 * abs(n @ light)))
    return faces


def build_scene(rng):
    light = np.array([0.4, -0.5, 0.77])
    light /= np.linalg.norm(light)
    def large():  # for the 10 m ground and walls: many small shapes
        return dead_leaves_texture(rng, 2048, shapes=5000, rmin=0.002, rmax=0.012)

    faces = [
        Face((-5, -5, 0), (10, 0, 0), (0, 10, 0), large(), 0.95),  # ground
        Face((-5, 5, 0), (10, 0, 0), (0, 0, 4), large(), 0.8),  # back wall
        Face((-5, -5, 0), (0, 10, 0), (0, 0, 4), large(), 0.7),  # side wall
    ]
    boxes = [
        ((0.0, 0.5, 0.0), (1.6, 1.2, 1.4)),
        ((-2.2, 2.4, 0.0), (1.4, 1.4, 2.4)),
        ((2.0, 2.2, 0.0), (1.2, 1.8, 0.9)),
        ((-1.6, -1.5, 0.0), (1.0, 1.0, 0.8)),
        ((1.8, -1.2, 0.0), (0.8, 1.3, 1.7)),
        ((-3.5, 0.2, 0.0), (1.0, 2.0, 1.2)),
    ]
    for center, size in boxes:
        faces += box_faces(rng, center, size, light)
    return faces


def look_at(center, target, roll_deg):
    """World-to-camera rotation R (rows = camera axes) of a camera at `center`
    looking at `target`, with z up in the world and a roll about the axis."""
    z = target - center
    z /= np.linalg.norm(z)
    x = np.cross(z, np.array([0.0, 0.0, 1.0]))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    r = np.deg2rad(roll_deg)
    xr = np.cos(r) * x + np.sin(r) * y
    yr = -np.sin(r) * x + np.cos(r) * y
    return np.stack([xr, yr, z])


def camera_path(n, sweep=100.0, orbit=None):
    """Centres and rotations: azimuth sweeps `sweep` degrees (default 100),
    elevation and roll oscillate, the look-at target wanders, so rotation axes
    vary. orbit (degrees): a level orbit instead (constant distance, a target
    on the vertical axis through the orbit's centre, elevation and roll
    oscillating by `orbit` degrees): at 0 every relative rotation is about the
    world's vertical axis, planar motion, a critical motion sequence for
    self-calibration with constant intrinsics (Sturm, CVPR 1997), the path of
    a photographer walking around an object at one height."""
    poses = []
    for i in range(n):
        s = i / max(n - 1, 1)
        az = np.deg2rad(-70 - sweep / 2 + sweep * s)
        if orbit is not None:
            # The target on the orbit's axis: every relative rotation is about
            # the vertical exactly when the wobble (degrees of elevation and
            # roll oscillation, a hand-held orbit) is 0.
            el = np.deg2rad(28.0 + orbit * np.sin(2.3 * np.pi * s))
            dist, roll = 10.5, orbit * np.sin(2 * np.pi * s + 0.5)
            target = np.array([0.0, 0.0, 0.7])
        else:
            el = np.deg2rad(28 + 14 * np.sin(2.3 * np.pi * s))
            dist = 10.5 + 1.2 * np.cos(1.7 * np.pi * s)
            target = np.array([0.6 * np.sin(3 * s), 0.8 - 0.8 * s, 0.7 + 0.3 * np.cos(2 * s)])
            roll = 14 * np.sin(2 * np.pi * s + 0.5)
        center = dist * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        poses.append((center, look_at(center, target, roll)))
    return poses


def max_distorted_radius(k1):
    """The largest distorted radius r (1 + k1 r^2) reaches on its branch through
    the origin: infinite for k1 >= 0; for k1 < 0 the mapping folds back at
    r^2 = -1 / (3 k1), where r_d = (2/3) / sqrt(-3 k1): image points beyond it
    are the image of no ray."""
    return np.inf if k1 >= 0 else (2.0 / 3.0) / np.sqrt(-3.0 * k1)


def undistort_normalized(xd, yd, k1):
    """The undistorted normalised coordinates (x, y) with (x, y)(1 + k1 r^2) =
    (xd, yd), r^2 = x^2 + y^2 (COLMAP's SIMPLE_RADIAL), on the branch through
    the origin: bisection on r in [0, r_fold] (k1 < 0) or [0, r_d] (k1 >= 0),
    where r (1 + k1 r^2) increases. Needs r_d < max_distorted_radius(k1)."""
    rd = np.hypot(xd, yd)
    lo = np.zeros_like(rd)
    hi = np.full_like(rd, 1.0 / np.sqrt(-3.0 * k1)) if k1 < 0 else rd.copy()
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        below = mid * (1.0 + k1 * mid * mid) < rd
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    scale = np.where(rd > 0, 0.5 * (lo + hi) / np.where(rd > 0, rd, 1.0), 1.0)
    return xd * scale, yd * scale


def render(faces, K, R, C, width, height, ss=3, k1=0.0):
    """Ray-cast the faces with ss x ss supersampling; returns uint8 RGB. With
    k1 != 0 the image has SIMPLE_RADIAL distortion: pixel = K (x, y, 1)(1 + k1
    r^2) in the normalised coordinates (x, y) of the ray."""
    Kinv = np.linalg.inv(K)
    offsets = (np.arange(ss) + 0.5) / ss - 0.5
    acc = np.zeros((height, width, 3), np.float64)
    js, is_ = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    for dy in offsets:
        for dx in offsets:
            # Pixel (u, v) has its centre at integer coordinates, as in COLMAP's
            # convention shifted by 0.5; we render u, v = j + 0.5 + dx so that
            # the image's pixel centres are at half-integers like COLMAP's.
            pix = np.stack([js + 0.5 + dx, is_ + 0.5 + dy, np.ones_like(js)], -1)
            if k1 != 0.0:
                n = pix @ Kinv.T
                x, y = undistort_normalized(n[..., 0] / n[..., 2], n[..., 1] / n[..., 2], k1)
                d = np.stack([x, y, np.ones_like(x)], -1) @ R  # R.T @ (x, y, 1)
            else:
                d = pix @ (R.T @ Kinv).T  # world ray directions
            best_t = np.full((height, width), np.inf)
            color = np.empty((height, width, 3))
            sky = np.clip(0.75 + 0.2 * d[..., 2:3] / np.linalg.norm(d, axis=-1, keepdims=True), 0, 1)
            color[:] = sky * np.array([0.85, 0.9, 1.0])
            for f in faces:
                denom = d @ f.n
                with np.errstate(divide="ignore", invalid="ignore"):
                    t = ((f.o - C) @ f.n) / denom
                p = C + t[..., None] * d
                q = p - f.o
                u = (q @ f.a) / (f.a @ f.a)
                v = (q @ f.b) / (f.b @ f.b)
                hit = (t > 1e-6) & (t < best_t) & (u >= 0) & (u <= 1) & (v >= 0) & (v <= 1)
                if not hit.any():
                    continue
                best_t[hit] = t[hit]
                th, tw = f.texture.shape[:2]
                x = u[hit] * (tw - 1)
                y = v[hit] * (th - 1)
                x0 = np.floor(x).astype(int).clip(0, tw - 2)
                y0 = np.floor(y).astype(int).clip(0, th - 2)
                fx = (x - x0)[:, None]
                fy = (y - y0)[:, None]
                tex = f.texture
                c = ((1 - fx) * (1 - fy) * tex[y0, x0] + fx * (1 - fy) * tex[y0, x0 + 1]
                     + (1 - fx) * fy * tex[y0 + 1, x0] + fx * fy * tex[y0 + 1, x0 + 1])
                color[hit] = c * f.shade
            acc += color
    return np.clip(acc / (ss * ss) * 255.0 + 0.5, 0, 255).astype(np.uint8)


_JOB = None  # (faces, K, poses, args), shared with forked workers


def _render_view(i):
    faces, K, poses, args = _JOB
    C, R = poses[i]
    name = f"{i:04d}.jpg"
    img = render(faces, K, R, C, args.width, args.height, args.supersampling, args.k1)
    Image.fromarray(img).save(os.path.join(args.output_path, "images", name), quality=95)
    return name


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--output_path", required=True)
    parser.add_argument("--num_views", type=int, default=12)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--supersampling", type=int, default=2)
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--focal", type=float, default=FOCAL, help="fx in pixels")
    parser.add_argument("--aspect", type=float, default=ASPECT, help="fy / fx")
    parser.add_argument("--skew", type=float, default=SKEW, help="K[0, 1] in pixels")
    parser.add_argument("--pp_offset", type=float, nargs=2, default=PP_OFFSET,
                        metavar=("DX", "DY"), help="principal point minus the image centre")
    parser.add_argument("--azimuth_sweep", type=float, default=100.0,
                        help="degrees of azimuth the camera path covers")
    parser.add_argument("--orbit", type=float, default=None, metavar="WOBBLE_DEG",
                        help="a level orbit with elevation and roll oscillating by this many "
                             "degrees (0: planar motion, critical for self-calibration)")
    parser.add_argument("--k1", type=float, default=0.0,
                        help="SIMPLE_RADIAL distortion (COLMAP's convention; 0: none)")
    args = parser.parse_args()

    rng = np.random.default_rng(args.seed)
    faces = build_scene(rng)
    cx = args.width / 2 + args.pp_offset[0]
    cy = args.height / 2 + args.pp_offset[1]
    K = np.array([[args.focal, args.skew, cx], [0, args.focal * args.aspect, cy], [0, 0, 1]])
    corners = np.array([[0, 0, 1], [args.width, 0, 1], [0, args.height, 1],
                        [args.width, args.height, 1]], float) @ np.linalg.inv(K).T
    corner_radius = np.hypot(corners[:, 0], corners[:, 1]).max()
    if corner_radius >= max_distorted_radius(args.k1):
        parser.error(f"--k1 {args.k1} is too strong for this field of view: the image corners "
                     f"(normalised radius {corner_radius:.3f}) lie beyond the radius where the "
                     f"SIMPLE_RADIAL mapping folds back ({max_distorted_radius(args.k1):.3f})")

    os.makedirs(os.path.join(args.output_path, "images"), exist_ok=True)
    os.makedirs(os.path.join(args.output_path, "gt_cameras"), exist_ok=True)
    np.savetxt(os.path.join(args.output_path, "K.txt"), K, fmt="%.10g")
    poses = camera_path(args.num_views, args.azimuth_sweep, args.orbit)
    global _JOB
    _JOB = (faces, K, poses, args)
    jobs = max(1, min(args.jobs, args.num_views))
    if jobs > 1:
        with multiprocessing.get_context("fork").Pool(jobs) as pool:
            for name in pool.imap(_render_view, range(args.num_views)):
                print(f"rendered {name}", flush=True)
    else:
        for i in range(args.num_views):
            print(f"rendered {_render_view(i)}", flush=True)
    for i, (C, R) in enumerate(poses):
        name = f"{i:04d}.jpg"
        with open(os.path.join(args.output_path, "gt_cameras", name + ".camera"), "w") as f:
            for row in K:
                f.write(" ".join(f"{v:.10g}" for v in row) + "\n")
            f.write(f"{args.k1:.10g} 0 0\n")
            for row in R.T:  # columns of R^T = camera axes in world
                f.write(" ".join(f"{v:.12g}" for v in row) + "\n")
            f.write(" ".join(f"{v:.12g}" for v in C) + "\n")
            f.write(f"{args.width} {args.height}\n")


if __name__ == "__main__":
    main()
