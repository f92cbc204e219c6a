"""Client helper: carries a received fingertrack.pose_t to the renderer's display time.

The same model as include/fingertrack/publish/pose_extrapolation.hpp (docs/lcm.md,
"Extrapolation"): rigid motion with constant base velocity and constant world angular velocity,
dR = exp([w]x dt), base += v dt, points x' = base' + dR (x - base), orientations q' = dR * q;
covariances grow by dt^2 sigma^2 I. A LOST pose is returned unchanged except for its utime.
Pure Python (math and copy only), so it runs without numpy.
"""

import copy
import math

VELOCITY_SIGMA = 0.5  # m/s, per axis
ANGULAR_VELOCITY_SIGMA = 5.0  # rad/s, per axis

_LOST = 0  # pose_t.LOST, restated so the helper needs no import of the generated type


def quat_multiply(a, b):
    """Hamilton product a * b of (w, x, y, z) quaternions."""
    return [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]


def quat_from_rotation_vector(r):
    angle = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    # sin(angle / 2) / angle, by its series where the division loses precision.
    s = 0.5 - angle * angle / 48.0 if angle < 1e-8 else math.sin(angle / 2.0) / angle
    return [math.cos(angle / 2.0), r[0] * s, r[1] * s, r[2] * s]


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def rotate(q, v):
    """v rotated by the unit quaternion q."""
    u = q[1:4]
    c = _cross(u, v)
    cc = _cross(u, c)
    return [v[i] + 2.0 * q[0] * c[i] + 2.0 * cc[i] for i in range(3)]


def extrapolate_pose(pose, display_utime, velocity_sigma=VELOCITY_SIGMA,
                     angular_velocity_sigma=ANGULAR_VELOCITY_SIGMA):
    """A copy of pose (a fingertrack.pose_t) at display_utime (microseconds since the epoch)."""
    out = copy.deepcopy(pose)
    out.utime = display_utime
    if pose.tracking_state == _LOST:
        return out
    dt = (display_utime - pose.utime) * 1e-6
    delta = quat_from_rotation_vector([w * dt for w in pose.angular_velocity])
    base_before = list(pose.base_position)
    base_after = [base_before[i] + pose.velocity[i] * dt for i in range(3)]

    def move(x):
        rotated = rotate(delta, [x[i] - base_before[i] for i in range(3)])
        return [base_after[i] + rotated[i] for i in range(3)]

    out.base_position = base_after
    out.tip_position = move(pose.tip_position)
    out.markers = [move(m) for m in pose.markers]
    out.base_orientation = quat_multiply(delta, pose.base_orientation)
    out.tip_orientation = quat_multiply(delta, pose.tip_orientation)

    position_growth = dt * dt * velocity_sigma * velocity_sigma
    orientation_growth = dt * dt * angular_velocity_sigma * angular_velocity_sigma
    out.tip_position_covariance = [list(row) for row in pose.tip_position_covariance]
    out.orientation_covariance = [list(row) for row in pose.orientation_covariance]
    for i in range(3):
        out.tip_position_covariance[i][i] += position_growth
        out.orientation_covariance[i][i] += orientation_growth
    return out
