"""The Python client helper against the exact rigid constant-velocity motion of
extrapolation_case.txt (the numbers of pose_extrapolation_test.cpp).

Usage: pose_extrapolation_test.py PYTHON_TYPES_DIR   (the directory holding fingertrack/)
"""
import math
import os
import sys

sys.path.insert(0, sys.argv[1])
from fingertrack import pose_t  # noqa: E402
from fingertrack.pose_extrapolation import extrapolate_pose  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))


def read_case():
    values = {}
    with open(os.path.join(HERE, "extrapolation_case.txt")) as f:
        for line in f:
            fields = line.split()
            if fields and not fields[0].startswith("#"):
                values[fields[0]] = fields[1:]
    return values


def exp(r):
    """Rodrigues: the rotation matrix of rotation vector r."""
    angle = math.sqrt(sum(x * x for x in r))
    if angle == 0.0:
        return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    k = [x / angle for x in r]
    K = [[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]]
    KK = matmul(K, K)
    s, c = math.sin(angle), 1.0 - math.cos(angle)
    return [[(1.0 if i == j else 0.0) + s * K[i][j] + c * KK[i][j] for j in range(3)] for i in range(3)]


def matmul(A, B):
    return [[sum(A[i][k] * B[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def matvec(A, v):
    return [sum(A[i][k] * v[k] for k in range(3)) for i in range(3)]


def quat_to_matrix(q):
    w, x, y, z = q
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]


def matrix_to_quat(R):
    # Shepperd's method, the largest of the four first.
    t = R[0][0] + R[1][1] + R[2][2]
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        return [0.25 * s, (R[2][1] - R[1][2]) / s, (R[0][2] - R[2][0]) / s, (R[1][0] - R[0][1]) / s]
    i = max(range(3), key=lambda k: R[k][k])
    j, k = (i + 1) % 3, (i + 2) % 3
    s = math.sqrt(1.0 + R[i][i] - R[j][j] - R[k][k]) * 2
    q = [0.0] * 4
    q[0] = (R[k][j] - R[j][k]) / s
    q[1 + i] = 0.25 * s
    q[1 + j] = (R[j][i] + R[i][j]) / s
    q[1 + k] = (R[k][i] + R[i][k]) / s
    return q


class Motion:
    def __init__(self):
        self.raw = read_case()

    def nums(self, key):
        return [float(v) for v in self.raw[key]]

    def R_base(self, dt):
        return matmul(exp([w * dt for w in self.nums("angular_velocity")]), exp(self.nums("base_rotation_vector")))

    def R_tip(self, dt):
        return matmul(exp([w * dt for w in self.nums("angular_velocity")]), exp(self.nums("tip_rotation_vector")))

    def base(self, dt):
        return [p + v * dt for p, v in zip(self.nums("base_position"), self.nums("velocity"))]

    def point(self, offset, dt):
        return [b + r for b, r in zip(self.base(dt), matvec(self.R_base(dt), offset))]

    def pose_at(self, dt):
        p = pose_t()
        p.utime = int(self.raw["utime"][0]) + round(dt * 1e6)
        p.tracking_state = pose_t.TRACKING
        p.base_position = self.base(dt)
        p.base_orientation = matrix_to_quat(self.R_base(dt))
        p.tip_position = self.point(self.nums("tip_offset"), dt)
        p.tip_orientation = matrix_to_quat(self.R_tip(dt))
        offsets = self.nums("marker_offsets")
        p.markers = [self.point(offsets[3 * m:3 * m + 3], dt) for m in range(4)]
        p.velocity = self.nums("velocity")
        p.angular_velocity = self.nums("angular_velocity")
        S, O = self.nums("tip_position_covariance"), self.nums("orientation_covariance")
        p.tip_position_covariance = [S[3 * r:3 * r + 3] for r in range(3)]
        p.orientation_covariance = [O[3 * r:3 * r + 3] for r in range(3)]
        p.alpha, p.beta = 0.7, 0.45
        return p


def distance(a, b):
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)))


def matrix_distance(A, B):
    return math.sqrt(sum((A[i][j] - B[i][j]) ** 2 for i in range(3) for j in range(3)))


def main():
    motion = Motion()
    start = motion.pose_at(0.0)
    sv, sw = motion.nums("velocity_sigma")[0], motion.nums("angular_velocity_sigma")[0]
    failures = []
    checks = 0

    def check(ok, what):
        nonlocal checks
        checks += 1
        if not ok:
            failures.append(what)

    for offset_us in motion.nums("display_offsets_us"):
        dt = offset_us * 1e-6
        truth = motion.pose_at(dt)
        p = extrapolate_pose(start, start.utime + int(offset_us), sv, sw)
        tag = "offset %g us: " % offset_us
        check(p.utime == truth.utime, tag + "utime")
        check(distance(p.base_position, truth.base_position) < 1e-14, tag + "base position")
        check(distance(p.tip_position, truth.tip_position) < 1e-14, tag + "tip position")
        for m in range(4):
            check(distance(p.markers[m], truth.markers[m]) < 1e-14, tag + "marker %d" % m)
        check(matrix_distance(quat_to_matrix(p.base_orientation), motion.R_base(dt)) < 1e-14, tag + "base orientation")
        check(matrix_distance(quat_to_matrix(p.tip_orientation), motion.R_tip(dt)) < 1e-14, tag + "tip orientation")
        check(p.alpha == start.alpha and list(p.velocity) == list(start.velocity), tag + "unchanged fields")
        for r in range(3):
            for c in range(3):
                gp = dt * dt * sv * sv if r == c else 0.0
                go = dt * dt * sw * sw if r == c else 0.0
                check(math.isclose(p.tip_position_covariance[r][c], start.tip_position_covariance[r][c] + gp,
                                   rel_tol=1e-15, abs_tol=1e-30), tag + "position covariance")
                check(math.isclose(p.orientation_covariance[r][c], start.orientation_covariance[r][c] + go,
                                   rel_tol=1e-15, abs_tol=1e-30), tag + "orientation covariance")
        # The result is still a pose_t the generated code can encode.
        check(len(p.encode()) == len(start.encode()), tag + "encodes")

    lost = motion.pose_at(0.0)
    lost.tracking_state = pose_t.LOST
    p = extrapolate_pose(lost, lost.utime + 30000)
    check(p.utime == lost.utime + 30000 and p.tip_position == lost.tip_position, "lost pose unchanged")
    check(start.utime == int(motion.raw["utime"][0]), "input not modified")

    for f in failures:
        print("FAILED:", f)
    print("%d passed, %d failed" % (checks - len(failures), len(failures)))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
