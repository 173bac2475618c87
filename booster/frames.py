"""Frame conventions every process shares: quaternion body-to-NED (scalar first), Euler display angles,
and the thesis's pitch. Pure functions on plain floats so the plant's and the FSW's loops can call them.
"""

from __future__ import annotations

import math
from typing import Protocol

from booster.mission import GeoReference

EARTH_RADIUS_M = 6_371_000.0  # mean Earth radius, the default of booster.mission.Environment

Quat = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]


def quat_multiply(a: Quat, b: Quat) -> Quat:
    """Hamilton product a (x) b, scalar first."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


class Indexable(Protocol):
    """Three floats by index: a tuple, a list or a numpy vector."""

    def __getitem__(self, index: int, /) -> float: ...


def quat_from_rotation_vector(rotation: Indexable) -> Quat:
    """The rotation by |v| radians about v, as a quaternion (scalar first); first order below 1e-12 rad."""
    x, y, z = float(rotation[0]), float(rotation[1]), float(rotation[2])
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-12:
        return (1.0, 0.5 * x, 0.5 * y, 0.5 * z)
    s = math.sin(0.5 * angle) / angle
    return (math.cos(0.5 * angle), s * x, s * y, s * z)


def quat_from_euler_rad(roll: float, pitch: float, yaw: float) -> Quat:
    """3-2-1 (yaw, pitch, roll) Euler angles to the body-to-NED quaternion (w, x, y, z)."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def euler_rad_from_quat(q: Quat) -> Vec3:
    """(roll, pitch, yaw) for display; pitch is clamped at +-90 deg (use `thesis_pitch_rad` past vertical)."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sin_pitch = 2.0 * (w * y - z * x)
    # NaN must stay NaN (a diverged estimate shown as such), which min/max would not keep.
    pitch = math.asin(max(-1.0, min(1.0, sin_pitch))) if math.isfinite(sin_pitch) else math.nan
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def rotation_matrix(q: Quat) -> tuple[Vec3, Vec3, Vec3]:
    """Rows of the body-to-NED direction cosine matrix: v_ned = R v_body."""
    w, x, y, z = q
    return (
        (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)),
        (2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)),
        (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)),
    )


def body_x_ned(q: Quat) -> Vec3:
    """The stage axis (towards the nose) in NED."""
    w, x, y, z = q
    return 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)


def thesis_pitch_rad(q: Quat, plane_heading_rad: float) -> float:
    """Elevation of the body x axis in the vertical trajectory plane of the given heading, in (-pi, pi].

    0 is horizontal pointing along the heading, pi/2 vertical (nose up), pi horizontal pointing back:
    the thesis's pitch that runs 0 to 180 deg through vertical, defined without Euler singularities.
    """
    bn, be, bd = body_x_ned(q)
    along = bn * math.cos(plane_heading_rad) + be * math.sin(plane_heading_rad)
    return math.atan2(-bd, along)


def tilt_rad(q: Quat) -> float:
    """Angle between the stage axis and the local vertical (up)."""
    bd = body_x_ned(q)[2]
    return math.acos(max(-1.0, min(1.0, -bd)))


# --- GPS: NED through the mission's reference point, spherical Earth (one mapping for every process) ------
def _wrap_lon_deg(lon_deg: float) -> float:
    """Into [-180, 180)."""
    return (lon_deg + 180.0) % 360.0 - 180.0


def ned_to_geodetic(
    pos_ned_m: Vec3, ref: GeoReference, earth_radius_m: float = EARTH_RADIUS_M
) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_m) of a NED offset from `ref`, spherical Earth, local tangent plane.

    Small-offset mapping lat = lat0 + n / R, lon = lon0 + e / (R cos lat0), alt = ref.alt_m - d; exact
    inverse of `geodetic_to_ned`, accurate as geography only for offsets much smaller than R. Longitude
    is wrapped into [-180, 180); latitude is not clamped.
    """
    n_m, e_m, d_m = pos_ned_m
    lat_deg = ref.lat_deg + math.degrees(n_m / earth_radius_m)
    lon_deg = ref.lon_deg + math.degrees(e_m / (earth_radius_m * math.cos(math.radians(ref.lat_deg))))
    return lat_deg, _wrap_lon_deg(lon_deg), ref.alt_m - d_m


def geodetic_to_ned(
    lat_deg: float, lon_deg: float, alt_m: float, ref: GeoReference, earth_radius_m: float = EARTH_RADIUS_M
) -> Vec3:
    """Inverse of `ned_to_geodetic`; the longitude difference is taken the short way round."""
    n_m = math.radians(lat_deg - ref.lat_deg) * earth_radius_m
    dlon_deg = _wrap_lon_deg(lon_deg - ref.lon_deg)
    e_m = math.radians(dlon_deg) * earth_radius_m * math.cos(math.radians(ref.lat_deg))
    return n_m, e_m, ref.alt_m - alt_m
