"""Our segment-box collision test against MuJoCo's own collision detection.

A segment is a capsule of radius 0; MuJoCo needs a positive radius, so each segment becomes
a capsule of tiny radius R along it, and MuJoCo's signed distance (``mj_geomDistance``)
between it and the box decides: clearly positive (> MARGIN) means apart, so ours must say
False; clearly negative (< -MARGIN) means the capsule's axis is inside the box deeper than
the radius, so ours must say True. Cases within the margin, where a radius of R (and its
rounded ends, which reach R past the end points) could change the answer, are where MuJoCo
cannot say, and are skipped; the tests assert that these are few.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from surereach.arms.kinematics import arm_hits, segment_hits_box  # noqa: E402

if not hasattr(mujoco, "mj_geomDistance"):
    pytest.skip("this mujoco has no mj_geomDistance", allow_module_level=True)

R = 1e-6
"""The capsules' radius."""
MARGIN = 10 * R
"""|signed distance| below this: MuJoCo cannot say (the radius could decide)."""
DISTMAX = 10.0
"""mj_geomDistance's search range; every case lies well within it."""

_XML = """
<mujoco>
  <worldbody>
    <body mocap="true"><geom type="capsule" size="0.1 0.5" contype="1" conaffinity="1"/></body>
    <body mocap="true"><geom type="box" size="0.5 0.5 0.5" contype="1" conaffinity="1"/></body>
  </worldbody>
</mujoco>
"""


class MujocoDistance:
    """MuJoCo's signed distance between the capsule of radius R along a segment and a box.

    One model of one capsule and one box on mocap bodies; each call resizes the geoms and
    moves the bodies, then runs MuJoCo's kinematics and ``mj_geomDistance``.
    """

    def __init__(self) -> None:
        self.m = mujoco.MjModel.from_xml_string(_XML)
        self.d = mujoco.MjData(self.m)
        # margin and gap would shift the distance MuJoCo reports
        assert not self.m.geom_margin.any() and not self.m.geom_gap.any()
        self.quat = np.empty(4)

    def __call__(self, p0, p1, box) -> float | None:
        """The signed distance, None for a segment of zero length (no capsule has one)."""
        u = p1 - p0
        length = float(np.linalg.norm(u))
        if length == 0.0:
            return None
        lo, hi = box[:3], box[3:]
        m, d = self.m, self.d
        m.geom_size[0] = (R, length / 2, 0.0)
        m.geom_size[1] = (hi - lo) / 2
        # the bounding spheres compiled for the original sizes must not prune anything
        m.geom_rbound[0] = length / 2 + R
        m.geom_rbound[1] = float(np.linalg.norm((hi - lo) / 2))
        mujoco.mju_quatZ2Vec(self.quat, u / length)   # the capsule's axis is its local z
        d.mocap_pos[0], d.mocap_quat[0] = (p0 + p1) / 2, self.quat
        d.mocap_pos[1], d.mocap_quat[1] = (lo + hi) / 2, (1.0, 0.0, 0.0, 0.0)
        mujoco.mj_kinematics(m, d)
        return float(mujoco.mj_geomDistance(m, d, 0, 1, DISTMAX, None))


def mujoco_says(dist: float | None) -> bool | None:
    """MuJoCo's verdict on a signed distance: True (meet), False (apart) or None (cannot say)."""
    if dist is None or abs(dist) <= MARGIN:
        return None
    return bool(dist < 0.0)


def random_cases(rng: np.random.Generator, n: int = 3000):
    """Segments and boxes (p0 (n, 3), p1 (n, 3), boxes (n, 6)), a fifth of each kind:

    - anywhere: end points uniform around the box;
    - tangent: through a point at distance s (log-uniform in 6e-6..1e-1: close, and a few
      within MARGIN) outside or inside a corner, an edge or a face, orthogonal to the outward
      direction there: near misses and shallow grazes (a face's tangents keep its
      coordinate exactly: Liang-Barsky's p == 0);
    - toward: aimed at a face, stopping at distance s short of it or s past it (a ray
      through the box that the segment does not reach);
    - inside: both end points inside the box;
    - outside: both end points within 0.2 of the box but beyond one face, at one distance
      from it (so that coordinate is constant: parallel to the face, outside its slab).
    """
    lo = rng.uniform(-1.0, 1.0, (n, 3))
    size = rng.uniform(0.05, 1.0, (n, 3))
    hi = lo + size
    boxes = np.hstack([lo, hi])
    p0, p1 = np.empty((n, 3)), np.empty((n, 3))
    kind = np.arange(n) % 5
    scale = size.max(axis=1)
    for i in range(n):
        lo_i, hi_i, sz = lo[i], hi[i], size[i]
        s = 10.0 ** rng.uniform(-5.2, -1.0)   # a few within MARGIN: the skipping is exercised
        if kind[i] == 0:
            p0[i], p1[i] = (rng.uniform(lo_i - sz, hi_i + sz) for _ in range(2))
        elif kind[i] == 1:
            # a boundary point: `free` axes anywhere on the box, the others at lo or hi
            free = rng.permutation(3)[:rng.integers(0, 3)]
            side = rng.integers(0, 2, 3)
            b = np.where(side == 1, hi_i, lo_i)
            b[free] = rng.uniform(lo_i[free], hi_i[free])
            # outward: a positive mix of the outward normals there, so the whole box lies
            # on the inner side of the plane through b orthogonal to it
            nrm = np.where(side == 1, 1.0, -1.0) * rng.uniform(0.1, 1.0, 3)
            nrm[free] = 0.0
            nrm /= np.linalg.norm(nrm)
            u = rng.normal(size=3)
            u -= (u @ nrm) * nrm
            u[np.abs(nrm) == 1.0] = 0.0   # a face's tangent keeps its coordinate exactly
            u /= np.linalg.norm(u)
            a = b + rng.choice([-1.0, 1.0]) * s * nrm
            p0[i] = a - rng.uniform(0.0, 1.0) * scale[i] * u
            p1[i] = a + rng.uniform(0.0, 1.0) * scale[i] * u
        elif kind[i] == 2:
            ax, hi_side = rng.integers(0, 3), rng.integers(0, 2)
            nrm = np.zeros(3)
            nrm[ax] = 1.0 if hi_side else -1.0
            b = rng.uniform(lo_i + 0.1 * sz, hi_i - 0.1 * sz)
            b[ax] = hi_i[ax] if hi_side else lo_i[ax]
            u = rng.normal(size=3)
            u += (abs(u @ nrm) + 0.3 - u @ nrm) * nrm   # pointing outward
            u /= np.linalg.norm(u)
            end = b - rng.choice([-1.0, 1.0]) * s * u   # s short of the face, or s past it
            p0[i], p1[i] = end + rng.uniform(0.05, 1.0) * scale[i] * u, end
        elif kind[i] == 3:
            p0[i], p1[i] = (rng.uniform(lo_i + 0.01 * sz, hi_i - 0.01 * sz) for _ in range(2))
        else:
            ax = rng.integers(0, 3)
            out = hi_i[ax] + rng.uniform(1e-3, 0.2) if rng.integers(0, 2) else lo_i[ax] - rng.uniform(1e-3, 0.2)
            for p in (p0, p1):
                p[i] = rng.uniform(lo_i - 0.2, hi_i + 0.2)
                p[i, ax] = out
    return p0, p1, boxes


@pytest.fixture(scope="module")
def distance():
    return MujocoDistance()


@pytest.fixture(scope="module")
def cases(distance):
    """The random cases and MuJoCo's verdict on each."""
    p0, p1, boxes = random_cases(np.random.default_rng(20240607))
    says = [mujoco_says(distance(a, b, box)) for a, b, box in zip(p0, p1, boxes)]
    return p0, p1, boxes, says


def disagreements(verdict, cases) -> tuple[int, list]:
    """How many cases MuJoCo decides, and those where `verdict(p0, p1, box)` differs."""
    p0, p1, boxes, says = cases
    decided, wrong = 0, []
    for i, s in enumerate(says):
        if s is None:
            continue
        decided += 1
        if bool(verdict(p0[i], p1[i], boxes[i])) != s:
            wrong.append((i, p0[i].tolist(), p1[i].tolist(), boxes[i].tolist(), s))
    return decided, wrong


def test_mujoco_distance_sanity(distance):
    """The distance helper on cases whose answer is known by hand."""
    box = np.array([0.0, 0.0, 0.0, 1.0, 1.0, 1.0])
    through = distance(np.array([-1.0, 0.5, 0.5]), np.array([2.0, 0.5, 0.5]), box)
    assert through == pytest.approx(-0.5 - R, abs=1e-9)   # pushed out sideways: half the box
    apart = distance(np.array([1.5, 0.0, 0.0]), np.array([1.5, 1.0, 1.0]), box)
    assert apart == pytest.approx(0.5 - R, abs=1e-9)
    short = distance(np.array([0.5, 0.5, 2.0]), np.array([0.5, 0.5, 1.001]), box)
    assert short == pytest.approx(0.001 - R, abs=1e-9)     # the rounded end reaches R further
    assert distance(np.ones(3), np.ones(3), box) is None


def test_segment_hits_box_agrees_with_mujoco(cases):
    decided, wrong = disagreements(segment_hits_box, cases)
    says = [s for s in cases[3] if s is not None]
    assert not wrong, f"{len(wrong)} disagreements with MuJoCo, first (i, p0, p1, box, mujoco): {wrong[:3]}"
    assert decided > 0.95 * len(cases[3])
    assert min(sum(says), len(says) - sum(says)) > 0.25 * len(says)   # both outcomes, in good numbers


def _mutant(ray=False, parallel=False, exit_check=True):
    """A pure-Python copy of segment_hits_box with a bug switched on: `ray` treats the segment
    as a ray beyond p1, `parallel` ignores segments parallel to a face pair outside it, no
    `exit_check` never rejects a segment that leaves one slab before entering another."""
    def hits(p0, p1, box):
        t0, t1 = 0.0, math.inf if ray else 1.0
        for a in range(3):
            d = p1[a] - p0[a]
            for p, q in ((-d, p0[a] - box[a]), (d, box[3 + a] - p0[a])):
                if p == 0.0:
                    if q < 0.0 and not parallel:
                        return False
                    continue
                r = q / p
                if p < 0.0:
                    if r > t1 and exit_check:
                        return False
                    t0 = max(t0, r)
                else:
                    if r < t0 and exit_check:
                        return False
                    t1 = min(t1, r)
        return True
    return hits


@pytest.mark.parametrize("verdict", [
    pytest.param(lambda p0, p1, box: not segment_hits_box(p0, p1, box), id="not"),
    pytest.param(_mutant(ray=True), id="ray"),
    pytest.param(_mutant(parallel=True), id="parallel"),
    pytest.param(_mutant(exit_check=False), id="no-exit-check"),
])
def test_comparison_flags_mutants(cases, verdict):
    """The comparison has teeth: each buggy variant disagrees with MuJoCo somewhere."""
    assert disagreements(verdict, cases)[1]


def test_unmutated_copy_agrees(cases):
    """The mutants' pure-Python base, bugs off, agrees: their flags are the bugs'."""
    assert not disagreements(_mutant(), cases)[1]


def test_arm_hits_agrees_with_mujoco(distance):
    """The Pusher arm at random postures against a few boxes: our verdict on the whole chain
    against MuJoCo's on capsules along each segment (meet if any pair clearly meets, apart if
    every pair is clearly apart, else undecided)."""
    from surereach.arms import pusher
    from surereach.errors import SurereachError
    try:
        arm = pusher()
    except SurereachError as exc:   # its model file comes with gymnasium
        pytest.skip(str(exc))
    rng = np.random.default_rng(7)
    # ahead of the shoulder below, and to its side above, and a thin wall further ahead: the
    # arm meets one of them in about half of its postures
    boxes = np.array([[0.10, -1.10, -0.50, 0.50, -0.65, -0.05],
                      [0.20, -0.55, 0.05, 0.60, -0.05, 0.45],
                      [0.60, -1.30, -0.60, 0.66, 0.20, 0.60],
                      [0.06, -0.64, -0.02, 0.09, -0.56, 0.02]])     # on the base-to-shoulder segment's circle
    base = np.asarray(arm.base, dtype=float)
    verdicts, wrong = [], []
    for q in arm.random_postures(200, rng):
        pts = np.asarray(arm.forward(q), dtype=float)
        ends = np.vstack([base, pts])
        # a zero-length segment (None) is a point its neighbours' capsules already cover
        says = [mujoco_says(distance(a, b, box)) for box in boxes for a, b in zip(ends[:-1], ends[1:])
                if np.any(a != b)]
        verdict = True if True in says else (False if all(s is False for s in says) else None)
        verdicts.append(verdict)
        if verdict is not None and bool(arm_hits(pts, base, boxes)) != verdict:
            wrong.append((q.tolist(), verdict))
    assert not wrong, f"{len(wrong)} postures disagree with MuJoCo, first (q, mujoco): {wrong[:3]}"
    decided = [v for v in verdicts if v is not None]
    assert len(decided) > 0.95 * len(verdicts)
    assert min(sum(decided), len(decided) - sum(decided)) > 0.2 * len(decided)
