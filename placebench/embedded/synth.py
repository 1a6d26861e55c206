"""The embedded default dataset: one railway route in Norway, rendered in three conditions.

Everything is generated from one seed with ``numpy.random.default_rng``; nothing is downloaded.
The world (route, terrain zones, trees, houses, poles, a station and a tunnel) is built once per
seed. Each condition (``summer``, ``winter``, ``dusk``) changes only the appearance of that world
(palette, snow, light, haze, sensor noise), and is traversed with its own speed profile and
camera mount, so that the same frame index shows different places in different conditions.

The camera looks forward from the front of the train, like the NRK Nordland recordings. A frame
is composed back to front: sky and clouds (by azimuth), distant mountains and nearer hills
(ridges sampled in world space, so they show parallax), the ground plane with rails, sleepers and
per-zone materials, then ribbons (forest edges, rock cuttings, the platform) and objects
(trees, houses, poles, lamps, signs), drawn far to near with OpenCV, then the camera response.

Public API
----------
- :func:`render_traversal` gives a :class:`Traversal`: the per-frame ground truth (time, arc
  length, speed, position) and a lazy iterator over its RGB frames.
- :func:`render_view` renders the view of one condition at any arc length (for tests).
- :func:`gps_log` gives a traversal's 1 Hz GPS log in NRK's format.
- :func:`generate_embedded_dataset` writes ``{condition}.mp4``, ``{condition}.gps.csv`` and
  ``dataset.json``, every file atomically.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import threading
from concurrent.futures import ProcessPoolExecutor
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import ffmpeg
import imageio_ffmpeg
import numpy as np
import pandas as pd
from scipy import ndimage

from placebench.atomic import atomic_path, write_json, write_text
from placebench.data.frametable import sha256_file

CONDITIONS = ("summer", "winter", "dusk")
DEFAULT_SEED = 2013
FPS = 25
WIDTH, HEIGHT = 320, 180
ROUTE_LENGTH_M = 2500.0
GENERATOR_VERSION = 1

# Where s = 0 lies: the Nordland line near Mosjøen. Positions use a local tangent plane, which
# is exact to well below the GPS noise over a few kilometres.
ORIGIN_LAT, ORIGIN_LON = 65.83600, 13.19000
_EARTH_RADIUS_M = 6371008.8
_KNOT_MPS = 1852.0 / 3600.0

# Camera: focal length in pixels (64 degrees horizontal field of view), nominal height of the
# lens above the rail heads and row of the horizon.
_FOCAL = WIDTH / 2 / math.tan(math.radians(32.0))
_CAM_HEIGHT_M = 3.1
_HORIZON_ROW = 0.44 * HEIGHT
_RAIL_HALF_GAUGE_M = 0.7175
_SLEEPER_SPACING_M = 0.6

# The route grid extends this far before s = 0 and beyond the route length: view distance
# plus the GPS log's margins.
_MARGIN_M = 900.0
_VIEW_M = 460.0
_GROUND_VIEW_M = 420.0


# --- route ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Route:
    """The centre line of the track on a 1 m grid of arc length.

    Attributes
    ----------
    s : ndarray of float64, shape (M,)
        Arc length in metres; 0 is the start of every traversal, ``length_m`` its end.
    east, north : ndarray of float64, shape (M,)
        Local tangent-plane coordinates in metres, (0, 0) at s = 0.
    heading : ndarray of float64, shape (M,)
        Direction of travel in radians, counter-clockwise from east (unwrapped).
    alt : ndarray of float64, shape (M,)
        Height above sea level in metres.
    length_m : float
    station_m : float
        Arc length of the station where every traversal stops.
    tunnel_m : tuple of float
        Arc lengths of the tunnel's entrance and exit.
    """

    s: np.ndarray
    east: np.ndarray
    north: np.ndarray
    heading: np.ndarray
    alt: np.ndarray
    length_m: float
    station_m: float
    tunnel_m: tuple[float, float]

    def point(self, s: np.ndarray | float, lateral: np.ndarray | float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """East and north (metres) of the point ``lateral`` metres right of the track at ``s``."""
        heading = np.interp(s, self.s, self.heading)
        east = np.interp(s, self.s, self.east) + lateral * np.sin(heading)
        north = np.interp(s, self.s, self.north) - lateral * np.cos(heading)
        return east, north


def _smooth_noise(rng: np.random.Generator, n: int, correlation: float) -> np.ndarray:
    """Zero-mean, unit-variance noise of length ``n`` correlated over about ``correlation`` samples."""
    noise = ndimage.gaussian_filter1d(rng.standard_normal(n + 8 * int(correlation)), correlation, mode="wrap")
    noise = noise[: n]
    return (noise - noise.mean()) / max(noise.std(), 1e-12)


def _make_route(rng: np.random.Generator, length_m: float) -> Route:
    """A railway alignment ``length_m`` long (plus margins), with its station and tunnel."""
    s = np.arange(-_MARGIN_M, length_m + _MARGIN_M + 1.0, 1.0)
    station_m = round(length_m * rng.uniform(0.38, 0.46))
    tunnel_start = round(length_m * rng.uniform(0.68, 0.76))
    tunnel_m = (float(tunnel_start), float(tunnel_start + round(rng.uniform(130.0, 180.0))))

    # Railway alignment: straights and arcs of 380-1100 m radius joined by 60 m transition
    # curves (a box filter turns the steps of curvature into linear ramps, i.e. clothoids).
    curvature = np.zeros_like(s)
    position, straight, sign = s[0], True, rng.choice([-1.0, 1.0])
    while position < s[-1]:
        extent = rng.uniform(150.0, 450.0) if straight else rng.uniform(180.0, 420.0)
        if not straight:
            sign = -sign if rng.random() < 0.7 else sign
            curvature[(s >= position) & (s < position + extent)] = sign / rng.uniform(380.0, 1100.0)
        position += extent
        straight = not straight
    curvature[np.abs(s - station_m) < 260.0] = 0.0  # stations lie on straight track
    curvature = ndimage.uniform_filter1d(curvature, 60, mode="nearest")

    start = int(np.searchsorted(s, 0.0))
    heading = np.cumsum(curvature)
    heading += rng.uniform(-math.pi, math.pi) - heading[start]
    east = np.cumsum(np.cos(heading))
    north = np.cumsum(np.sin(heading))
    alt = 48.0 + 14.0 * _smooth_noise(rng, len(s), 300.0)
    return Route(
        s=s,
        east=east - east[start],
        north=north - north[start],
        heading=heading,
        alt=alt,
        length_m=float(length_m),
        station_m=float(station_m),
        tunnel_m=tunnel_m,
    )


def _to_lat_lon(east: np.ndarray, north: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lat = ORIGIN_LAT + np.degrees(north / _EARTH_RADIUS_M)
    lon = ORIGIN_LON + np.degrees(east / (_EARTH_RADIUS_M * math.cos(math.radians(ORIGIN_LAT))))
    return lat, lon


# --- world: zones, ribbons and objects ------------------------------------------------------

# Zones of the land beside the track, chosen per side along the route.
FOREST, FIELD, LAKE, TOWN, ROCK, TUNNEL = range(6)

# Ground materials.
(BALLAST, SHOULDER, GRASS, FIELD_A, FIELD_B, WATER, SHORE, MOSS, GRAVEL, STONE, TUNNEL_FLOOR,
 SLEEPER, RAIL) = range(13)
# Mixtures for distances where a pixel covers several sleepers, or a rail covers part of a pixel.
BED, RAIL_HALF, RAIL_FIFTH = range(13, 16)
_N_MATERIALS = 16

# Object kinds.
SPRUCE, BIRCH, POLE, LAMP, SIGN, SIGNAL, BOULDER, HOUSE = range(8)


@dataclass(frozen=True)
class Ribbon:
    """A surface between two edges running along the track (forest edge, rock cut, platform).

    Each edge is given per vertex as lateral offset (metres right of the track) and height
    (metres above the rail heads); vertices are at arc lengths ``v``.
    """

    v: np.ndarray
    lateral_a: np.ndarray
    height_a: np.ndarray
    lateral_b: np.ndarray
    height_b: np.ndarray
    colour: str
    tint: float
    east_a: np.ndarray | None = None  # world coordinates of the edges, filled in by :func:`make_world`
    north_a: np.ndarray | None = None
    east_b: np.ndarray | None = None
    north_b: np.ndarray | None = None


@dataclass(frozen=True)
class World:
    """The geometry of the world, shared by every condition.

    ``zones`` is an int8 array of shape (2, M): the zone left (row 0) and right (row 1) of the
    track at each route grid point. Objects are columns of equal length sorted by ``v``.
    """

    route: Route
    zones: np.ndarray
    ribbons: tuple[Ribbon, ...]
    v: np.ndarray
    lateral: np.ndarray
    kind: np.ndarray
    height: np.ndarray
    width: np.ndarray
    tint: np.ndarray
    variant: np.ndarray  # colour of a house's walls (0-3); 1 for a kilometre post
    house: np.ndarray  # row in ``houses`` of each house, -1 for other kinds
    houses: np.ndarray  # (n_houses, 4): length, depth, wall height, roof height in metres
    house_corners: np.ndarray  # (n_houses, 10, 3): see :func:`_house_corners`
    house_heading: np.ndarray  # (n_houses,) direction of each house's ridge, radians
    ribbon_starts: np.ndarray  # (n_ribbons,) first and last arc length of each ribbon
    ribbon_ends: np.ndarray
    pole_side: float


def _zone_plan(rng: np.random.Generator, route: Route) -> np.ndarray:
    """Zone left and right of the track along the route, int8 (2, M): random stretches of
    forest, field, lake and village; a village at the station; a rock cut around the tunnel."""
    s = route.s
    zones = np.empty((2, len(s)), dtype=np.int8)
    weights = np.array([0.42, 0.30, 0.16, 0.12])
    position = s[0]
    while position <= s[-1]:
        extent = rng.uniform(90.0, 320.0)
        left = rng.choice(4, p=weights)
        right = left if rng.random() < 0.55 else rng.choice(4, p=weights)
        span = (s >= position) & (s < position + extent)
        zones[0, span], zones[1, span] = left, right
        position += extent
    near_station = np.abs(s - route.station_m) < 150.0
    zones[:, near_station] = TOWN
    entrance, exit_ = route.tunnel_m
    zones[:, (s >= entrance - 80.0) & (s < exit_ + 45.0)] = ROCK
    zones[:, (s >= entrance) & (s < exit_)] = TUNNEL
    return zones


def _zone_runs(zones: np.ndarray, s: np.ndarray, side: int, zone: int) -> list[tuple[float, float]]:
    inside = np.concatenate([[False], zones[side] == zone, [False]])
    edges = np.flatnonzero(np.diff(inside.astype(np.int8)))
    return [(float(s[a]), float(s[b - 1])) for a, b in zip(edges[::2], edges[1::2])]


def _ribbons(rng: np.random.Generator, route: Route, zones: np.ndarray) -> list[Ribbon]:
    """Forest edges (near in forests, far beyond fields and lakes), rock cut walls, the platform."""
    ribbons: list[Ribbon] = []
    for side, sign in ((0, -1.0), (1, 1.0)):
        for start, end in _zone_runs(zones, route.s, side, FOREST):
            v = np.arange(start, end + 1.0, 2.5)
            lateral = sign * (rng.uniform(7.0, 11.0) + 1.2 * _smooth_noise(rng, len(v), 6.0))
            spikes = np.where(np.arange(len(v)) % 2 == 0, 2.5, -1.5) * rng.uniform(0.6, 1.4, len(v))
            top = rng.uniform(12.0, 16.0) + 2.0 * _smooth_noise(rng, len(v), 5.0) + spikes
            ribbons.append(Ribbon(v, lateral, top, lateral, np.zeros_like(v), "forest", rng.uniform(0.8, 1.2)))
        for zone, distance in ((FIELD, (80.0, 110.0)), (LAKE, (95.0, 115.0))):
            for start, end in _zone_runs(zones, route.s, side, zone):
                v = np.arange(start - 40.0, end + 40.0, 6.0)
                lateral = sign * (rng.uniform(*distance) + 6.0 * _smooth_noise(rng, len(v), 4.0))
                top = rng.uniform(13.0, 18.0) + 3.0 * _smooth_noise(rng, len(v), 3.0)
                ribbons.append(Ribbon(v, lateral, top, lateral, np.zeros_like(v), "forest", rng.uniform(0.7, 1.0)))
        for start, end in _zone_runs(zones, route.s, side, ROCK):
            v = np.arange(start, end + 1.0, 2.0)
            ramp = np.clip(np.minimum(v - start, end - v) / 25.0, 0.15, 1.0)
            top = ramp * (rng.uniform(6.0, 9.0) + 1.5 * _smooth_noise(rng, len(v), 3.0))
            lateral = sign * (3.6 + 0.4 * _smooth_noise(rng, len(v), 4.0))
            ribbons.append(Ribbon(v, lateral, top, lateral, np.zeros_like(v), "rock", rng.uniform(0.85, 1.15)))
    # The platform on the right of the track at the station: its top and its front face.
    v = np.arange(route.station_m - 75.0, route.station_m + 75.0, 5.0)
    ones = np.ones_like(v)
    ribbons.append(Ribbon(v, 2.1 * ones, 0.75 * ones, 5.5 * ones, 0.75 * ones, "platform", 1.0))
    ribbons.append(Ribbon(v, 2.1 * ones, 0.75 * ones, 2.1 * ones, 0.0 * ones, "platform_edge", 1.0))
    return ribbons


def _objects(rng: np.random.Generator, route: Route, zones: np.ndarray) -> dict[str, Any]:
    """Trees, houses, poles, lamps and signs by zone, as the object columns of :class:`World`."""
    rows: list[tuple[float, float, int, float, float, float, int, int]] = []
    houses: list[tuple[float, float, float, float]] = []

    def add(v, lateral, kind, height, width, variant=0, house=-1):
        rows.append((v, lateral, kind, height, width, rng.uniform(0.85, 1.15), variant, house))

    def add_tree(v, sign, kind, clearance, height):
        # Crown width from the height; the track is kept clear of branches by ``clearance`` metres.
        width = height * (rng.uniform(0.55, 0.8) if kind == SPRUCE else rng.uniform(0.5, 0.62))
        add(v, sign * (clearance + width / 2), kind, height, width)

    def add_house(v, lateral, length, depth, wall, roof, colour):
        houses.append((length, depth, wall, roof))
        add(v, lateral, HOUSE, wall + roof, length, colour, len(houses) - 1)

    s = route.s
    for side, sign in ((0, -1.0), (1, 1.0)):
        zone_at = zones[side]
        v = s[0] + rng.exponential(6.0)
        while v < s[-1]:
            zone = zone_at[int(v - s[0])]
            if zone == FOREST:
                kind = SPRUCE if rng.random() < 0.8 else BIRCH
                add_tree(v, sign, kind, rng.uniform(2.6, 5.0), rng.uniform(7.0, 16.0 if kind == SPRUCE else 12.0))
                v += rng.exponential(7.0) + 1.0
            elif zone == FIELD:
                pick = rng.random()
                if pick < 0.12:
                    length, depth = rng.uniform(9.0, 16.0), rng.uniform(6.0, 9.0)
                    add_house(v, sign * rng.uniform(22.0, 60.0), length, depth, rng.uniform(3.0, 5.0),
                              rng.uniform(2.0, 3.5), int(rng.choice(4, p=[0.5, 0.3, 0.1, 0.1])))
                elif pick < 0.7:
                    add_tree(v, sign, BIRCH, rng.uniform(6.0, 42.0), rng.uniform(6.0, 12.0))
                else:
                    add_tree(v, sign, SPRUCE, rng.uniform(4.0, 36.0), rng.uniform(6.0, 14.0))
                v += rng.exponential(16.0) + 3.0
            elif zone == LAKE:
                if rng.random() < 0.5:
                    add(v, sign * rng.uniform(4.0, 8.5), BOULDER, rng.uniform(0.5, 1.4), 0.0)
                else:
                    add_tree(v, sign, BIRCH, rng.uniform(2.8, 5.0), rng.uniform(5.0, 9.0))
                v += rng.exponential(18.0) + 4.0
            elif zone == TOWN:
                if rng.random() < 0.55 and (sign < 0 or abs(v - route.station_m) > 35.0):
                    length, depth = rng.uniform(8.0, 14.0), rng.uniform(6.0, 9.0)
                    add_house(v, sign * rng.uniform(10.0, 26.0), length, depth, rng.uniform(3.0, 6.5),
                              rng.uniform(1.8, 3.2), int(rng.integers(4)))
                    v += length + rng.uniform(5.0, 14.0)
                else:
                    add_tree(v, sign, BIRCH, rng.uniform(5.0, 17.0), rng.uniform(6.0, 10.0))
                    v += rng.uniform(6.0, 14.0)
            else:
                v += 5.0
    for v in np.arange(route.station_m - 60.0, route.station_m + 61.0, 30.0):
        add(v, 4.8, LAMP, 4.5, 0.0)
    add_house(route.station_m, 11.5, 22.0, 9.0, 6.0, 3.5, 2)  # the station building
    add(route.station_m - 240.0, -2.8, SIGNAL, 5.5, 0.0)
    add(route.station_m + 90.0, 2.8, SIGN, 2.6, 1.6)  # station name board
    for v in np.arange(0.0, route.length_m + 1.0, 500.0):
        add(v + 13.0, -2.7, SIGN, 1.3, 0.5, 1)  # kilometre posts
    entrance, exit_ = route.tunnel_m
    pole_side = -5.6
    for v in np.arange(s[0], s[-1], 45.0):
        if not entrance - 60.0 < v < exit_ + 40.0:
            add(v + rng.uniform(-2.0, 2.0), pole_side, POLE, 7.5, 0.0)

    table = np.array(sorted(rows), dtype=np.float64)
    return {
        "v": table[:, 0],
        "lateral": table[:, 1],
        "kind": table[:, 2].astype(np.int8),
        "height": table[:, 3],
        "width": table[:, 4],
        "tint": table[:, 5],
        "variant": table[:, 6].astype(np.int64),
        "house": table[:, 7].astype(np.int64),
        "houses": np.array(houses, dtype=np.float64),
        "pole_side": pole_side,
    }


def _placed(ribbon: Ribbon, route: Route) -> Ribbon:
    east_a, north_a = route.point(ribbon.v, ribbon.lateral_a)
    east_b, north_b = route.point(ribbon.v, ribbon.lateral_b)
    return dataclasses.replace(ribbon, east_a=east_a, north_a=north_a, east_b=east_b, north_b=north_b)


@functools.lru_cache(maxsize=4)
def make_world(seed: int = DEFAULT_SEED, length_m: float = ROUTE_LENGTH_M) -> World:
    """Build the world of ``seed``: the same for every condition.

    Cached: the returned object and its arrays must not be modified.
    """
    rng = np.random.default_rng([seed, 0])
    route = _make_route(rng, length_m)
    zones = _zone_plan(rng, route)
    ribbons = tuple(_placed(ribbon, route) for ribbon in _ribbons(rng, route, zones))
    objects = _objects(rng, route, zones)
    is_house = objects["house"] >= 0
    order = np.argsort(objects["house"][is_house])
    house_v, house_lateral = objects["v"][is_house][order], objects["lateral"][is_house][order]
    return World(route=route, zones=zones, ribbons=ribbons, **objects,
                 house_corners=_house_corners(route, house_v, house_lateral, objects["houses"]),
                 house_heading=np.interp(house_v, route.s, route.heading),
                 ribbon_starts=np.array([r.v[0] for r in ribbons]), ribbon_ends=np.array([r.v[-1] for r in ribbons]))


# --- conditions: the appearance of the world ------------------------------------------------


@dataclass(frozen=True)
class Style:
    """How one condition looks. Colours are RGB in 0..255."""

    sky_top: tuple[float, float, float]
    sky_horizon: tuple[float, float, float]
    cloud: tuple[float, float, float]
    cloud_cover: float
    mountain: tuple[float, float, float]
    snow: tuple[float, float, float]
    snowline_m: float
    hills: tuple[float, float, float]
    haze: tuple[float, float, float]
    haze_m: float
    ground: dict[int, tuple[float, float, float]]
    texture: dict[int, float]
    colours: dict[str, tuple[float, float, float]]
    sun_azimuth_deg: float | None
    contrast: float
    brightness: float
    gamma: tuple[float, float, float]
    noise_sigma: float
    lights: bool
    leaves: bool


_SUMMER = Style(
    sky_top=(62, 122, 205), sky_horizon=(182, 207, 232), cloud=(246, 246, 250), cloud_cover=0.42,
    mountain=(96, 112, 138), snow=(236, 240, 246), snowline_m=720.0, hills=(46, 78, 52),
    haze=(178, 196, 214), haze_m=2600.0,
    ground={BALLAST: (122, 112, 100), SHOULDER: (104, 112, 72), GRASS: (78, 126, 48), FIELD_A: (156, 160, 72),
            FIELD_B: (104, 140, 52), WATER: (64, 98, 132), SHORE: (126, 118, 104), MOSS: (58, 82, 40),
            GRAVEL: (138, 132, 122), STONE: (112, 108, 104), TUNNEL_FLOOR: (64, 60, 56), SLEEPER: (92, 72, 56),
            RAIL: (150, 146, 144)},
    texture={BALLAST: 0.45, SHOULDER: 0.40, GRASS: 0.38, FIELD_A: 0.22, FIELD_B: 0.25, WATER: 0.22, SHORE: 0.42,
             MOSS: 0.45, GRAVEL: 0.30, STONE: 0.35, TUNNEL_FLOOR: 0.3, SLEEPER: 0.2, RAIL: 0.0},
    colours={"spruce": (38, 68, 38), "forest": (34, 58, 34), "birch_crown": (104, 156, 66),
             "birch_trunk": (226, 224, 214), "wall0": (164, 42, 36),
             "wall1": (232, 230, 222), "wall2": (216, 180, 92), "wall3": (122, 142, 162), "roof": (58, 54, 54),
             "window": (42, 52, 62), "rock": (122, 118, 112), "pole": (92, 76, 60), "wire": (40, 40, 40),
             "platform": (152, 150, 144), "platform_edge": (112, 108, 102), "lamp": (90, 92, 96),
             "light": (210, 210, 200), "sign": (236, 236, 236), "signal": (200, 40, 30),
             "portal": (172, 170, 164), "hole": (8, 8, 8), "boulder": (132, 128, 122),
             "hill_face": (52, 82, 48)},
    sun_azimuth_deg=200.0, contrast=1.06, brightness=0.0, gamma=(1.0, 1.0, 1.0), noise_sigma=1.5, lights=False,
    leaves=True,
)

_WINTER = Style(
    sky_top=(176, 182, 194), sky_horizon=(214, 218, 226), cloud=(198, 202, 210), cloud_cover=0.75,
    mountain=(214, 218, 228), snow=(238, 240, 246), snowline_m=0.0, hills=(150, 158, 162),
    haze=(212, 216, 224), haze_m=380.0,
    ground={BALLAST: (188, 188, 194), SHOULDER: (222, 225, 232), GRASS: (228, 231, 238), FIELD_A: (232, 234, 240),
            FIELD_B: (230, 232, 239), WATER: (212, 220, 230), SHORE: (224, 226, 232), MOSS: (218, 222, 230),
            GRAVEL: (206, 206, 212), STONE: (196, 198, 204), TUNNEL_FLOOR: (70, 68, 66), SLEEPER: (196, 196, 202),
            RAIL: (92, 92, 98)},
    texture={BALLAST: 0.16, SHOULDER: 0.05, GRASS: 0.04, FIELD_A: 0.03, FIELD_B: 0.03, WATER: 0.03, SHORE: 0.06,
             MOSS: 0.06, GRAVEL: 0.10, STONE: 0.12, TUNNEL_FLOOR: 0.2, SLEEPER: 0.05, RAIL: 0.0},
    colours={"spruce": (66, 84, 78), "forest": (86, 98, 96), "birch_crown": (150, 144, 140),
             "birch_trunk": (206, 206, 202), "wall0": (158, 48, 42),
             "wall1": (224, 224, 220), "wall2": (206, 176, 100), "wall3": (124, 140, 158), "roof": (236, 238, 243),
             "window": (52, 60, 70), "rock": (160, 162, 168), "pole": (86, 74, 62), "wire": (70, 70, 72),
             "platform": (224, 226, 232), "platform_edge": (150, 150, 152), "lamp": (96, 98, 102),
             "light": (214, 214, 206), "sign": (236, 236, 236), "signal": (200, 50, 40),
             "portal": (176, 176, 180), "hole": (10, 10, 12), "boulder": (230, 232, 238),
             "hill_face": (200, 206, 212)},
    sun_azimuth_deg=None, contrast=0.86, brightness=20.0, gamma=(1.0, 1.0, 0.96), noise_sigma=2.0, lights=False,
    leaves=False,
)

_DUSK = Style(
    sky_top=(38, 44, 92), sky_horizon=(236, 136, 78), cloud=(108, 66, 96), cloud_cover=0.5,
    mountain=(70, 58, 92), snow=(196, 150, 164), snowline_m=820.0, hills=(30, 32, 44),
    haze=(150, 96, 92), haze_m=1300.0,
    ground={BALLAST: (86, 76, 72), SHOULDER: (72, 70, 48), GRASS: (64, 76, 38), FIELD_A: (132, 104, 58),
            FIELD_B: (96, 78, 48), WATER: (150, 98, 96), SHORE: (88, 80, 74), MOSS: (56, 52, 34),
            GRAVEL: (96, 90, 86), STONE: (84, 80, 80), TUNNEL_FLOOR: (46, 42, 40), SLEEPER: (66, 52, 44),
            RAIL: (170, 120, 96)},
    texture={BALLAST: 0.35, SHOULDER: 0.32, GRASS: 0.30, FIELD_A: 0.20, FIELD_B: 0.22, WATER: 0.12, SHORE: 0.3,
             MOSS: 0.35, GRAVEL: 0.25, STONE: 0.3, TUNNEL_FLOOR: 0.3, SLEEPER: 0.2, RAIL: 0.0},
    colours={"spruce": (28, 40, 32), "forest": (24, 34, 30), "birch_crown": (196, 148, 46),
             "birch_trunk": (170, 160, 150), "wall0": (120, 36, 34),
             "wall1": (168, 150, 150), "wall2": (160, 124, 70), "wall3": (84, 90, 108), "roof": (42, 38, 40),
             "window": (255, 206, 110), "rock": (84, 78, 80), "pole": (52, 42, 36), "wire": (24, 22, 26),
             "platform": (104, 98, 98), "platform_edge": (76, 70, 70), "lamp": (60, 58, 60),
             "light": (255, 236, 180), "sign": (170, 160, 160), "signal": (255, 60, 40),
             "portal": (104, 100, 100), "hole": (4, 4, 6), "boulder": (92, 86, 84),
             "hill_face": (30, 36, 34)},
    sun_azimuth_deg=275.0, contrast=0.8, brightness=-40.0, gamma=(1.05, 1.2, 1.35), noise_sigma=8.0, lights=True,
    leaves=True,
)

STYLES = {"summer": _SUMMER, "winter": _WINTER, "dusk": _DUSK}


def _check_condition(condition: str) -> int:
    if condition not in STYLES:
        raise ValueError(f"unknown condition {condition!r}; known: {', '.join(CONDITIONS)}")
    return CONDITIONS.index(condition)


@dataclass(frozen=True)
class _Look:
    """Per-condition tables derived from a :class:`Style` and the seed."""

    style: Style
    layers: np.ndarray  # (3, _PANO_ROWS, _PANO_WIDTH, 3) uint8: sky, mountains, hills by azimuth
    ground: np.ndarray  # (materials, 3) float32
    texture_amp: np.ndarray  # (materials,) float32
    response: np.ndarray  # (256, 1, 3) uint8 camera response (a LUT per channel)
    noise_up: np.ndarray  # (bank, H, W, 3) uint8: positive part of the sensor noise
    noise_down: np.ndarray  # same: negative part
    colours: dict[str, tuple[float, float, float]]
    haze: tuple[float, float, float]


# Rows of the azimuth panoramas: row j is _PANO_TOP - j pixels above the horizon (the last rows
# lie just below it, under the foot of the hills).
_PANO_ROWS = 156
_PANO_TOP = _PANO_ROWS - 1 - 6
_PANO_WIDTH = int(round(2 * math.pi * _FOCAL))
_MOUNTAIN_M, _HILL_M = 6000.0, 1300.0


def _periodic_noise(rng: np.random.Generator, shape: tuple[int, int], sigma: tuple[float, float]) -> np.ndarray:
    field = ndimage.gaussian_filter(rng.standard_normal(shape), sigma, mode="wrap")
    return ((field - field.mean()) / field.std()).astype(np.float32)


def _hazed_array(colour: np.ndarray, distance: float, style: Style) -> np.ndarray:
    amount = 1.0 - math.exp(-distance / style.haze_m)
    return colour * (1.0 - amount) + np.asarray(style.haze, np.float32) * amount


@functools.lru_cache(maxsize=8)
def _look(condition: str, seed: int) -> _Look:
    rng = np.random.default_rng([seed, 1, _check_condition(condition)])
    style = STYLES[condition]
    shape = (_PANO_ROWS, _PANO_WIDTH)
    above = (_PANO_TOP - np.arange(_PANO_ROWS, dtype=np.float32))[:, None, None]  # pixels above horizon
    up = np.clip(above / _PANO_TOP, 0.0, 1.0)
    horizon, top = np.asarray(style.sky_horizon, np.float32), np.asarray(style.sky_top, np.float32)
    sky = np.broadcast_to(horizon + (top - horizon) * up ** 0.6, (*shape, 3))
    clouds = _periodic_noise(rng, shape, (6.0, 28.0)) + 0.5 * _periodic_noise(rng, shape, (2.0, 6.0))
    threshold = np.quantile(clouds, 1.0 - style.cloud_cover)
    cover = np.clip((clouds - threshold) / 0.8, 0.0, 1.0)[..., None] * np.clip(up * 4.0, 0.0, 1.0)
    sky = sky * (1.0 - cover) + np.asarray(style.cloud, np.float32) * cover

    streaks = _periodic_noise(rng, shape, (1.5, 3.0))[..., None]
    mountains = np.asarray(style.mountain, np.float32) * (1.0 + 0.10 * streaks)
    snow = above > _FOCAL * (style.snowline_m - _CAM_HEIGHT_M) / _MOUNTAIN_M
    mountains = np.where(snow, np.asarray(style.snow, np.float32) * (1.0 + 0.03 * streaks), mountains)
    mountains = _hazed_array(mountains, _MOUNTAIN_M * 0.5, style)
    woods = _periodic_noise(rng, shape, (1.0, 1.5))[..., None]
    hills = _hazed_array(np.asarray(style.hills, np.float32) * (1.0 + 0.14 * woods), _HILL_M, style)
    layers = np.clip(np.stack([sky, mountains, hills]), 0, 255).astype(np.uint8)

    ground = np.zeros((_N_MATERIALS, 3), np.float32)
    amp = np.zeros(_N_MATERIALS, np.float32)
    for material, colour in style.ground.items():
        ground[material] = colour
        amp[material] = style.texture[material]
    ground[BED] = 0.6 * ground[BALLAST] + 0.4 * ground[SLEEPER]
    ground[RAIL_HALF] = 0.5 * ground[RAIL] + 0.5 * ground[BED]
    ground[RAIL_FIFTH] = 0.2 * ground[RAIL] + 0.8 * ground[BED]
    amp[BED] = 0.5 * amp[BALLAST]

    levels = np.arange(256, dtype=np.float64) / 255.0
    response = np.empty((256, 1, 3), np.uint8)
    for channel in range(3):
        curve = 255.0 * levels ** style.gamma[channel]
        curve = (curve - 128.0) * style.contrast + 128.0 + style.brightness
        response[:, 0, channel] = np.clip(np.round(curve), 0, 255).astype(np.uint8)

    noise = np.round(rng.normal(0.0, style.noise_sigma, (6, HEIGHT, WIDTH, 3)))
    return _Look(
        style=style,
        layers=layers,
        ground=ground,
        texture_amp=amp,
        response=response,
        noise_up=np.clip(noise, 0, 255).astype(np.uint8),
        noise_down=np.clip(-noise, 0, 255).astype(np.uint8),
        colours={name: tuple(float(c) for c in value) for name, value in style.colours.items()},
        haze=tuple(float(c) for c in style.haze),
    )


@functools.lru_cache(maxsize=4)
def _terrain(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Height fields (metres) of hills and mountains on 64 m and 256 m grids; ground textures."""
    rng = np.random.default_rng([seed, 2])
    hills = 55.0 + 45.0 * _periodic_noise(rng, (256, 256), (3.0, 3.0))
    mountains = 520.0 + 260.0 * _periodic_noise(rng, (256, 256), (2.5, 2.5))
    fine = _periodic_noise(rng, (512, 512), (1.2, 1.2))
    coarse = _periodic_noise(rng, (256, 256), (4.0, 4.0))
    return np.clip(hills, 8.0, None), np.clip(mountains, 60.0, None), fine, coarse


# --- speed profile --------------------------------------------------------------------------


@dataclass(frozen=True)
class SpeedProfile:
    """Arc length and speed of the train against time, stops included.

    ``t`` (seconds from the start of the video) is strictly increasing; ``s`` (metres) and
    ``v`` (metres per second) are piecewise linear in it. Outside ``t[0]..t[-1]`` the train is
    taken to run on at its first and last speed.
    """

    t: np.ndarray
    s: np.ndarray
    v: np.ndarray
    stops: tuple[tuple[float, float, float], ...]  # (arc length m, start s, duration s)

    def position(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        s = np.interp(t, self.t, self.s)
        s = np.where(t < self.t[0], self.s[0] + self.v[0] * (t - self.t[0]), s)
        return np.where(t > self.t[-1], self.s[-1] + self.v[-1] * (t - self.t[-1]), s)

    def speed(self, t: np.ndarray) -> np.ndarray:
        return np.interp(np.asarray(t, dtype=np.float64), self.t, self.v)


def _limit_acceleration(v_cap: np.ndarray, ds: float, accel: float, brake: float) -> np.ndarray:
    """Fastest speed under ``v_cap`` reachable with the given acceleration and braking (m/s^2).

    With w = v^2 the forward rule w[i+1] <= w[i] + 2 a ds is a running minimum of
    w - 2 a ds i; the backward rule for braking is the same on the reversed array.
    """
    w = v_cap ** 2
    steps = 2.0 * ds * np.arange(len(w))
    w = np.minimum.accumulate(w - accel * steps) + accel * steps
    w = (np.minimum.accumulate((w[::-1] - brake * steps)) + brake * steps)[::-1]
    return np.sqrt(np.maximum(w, 0.0))


def _speed_profile(world: World, condition_index: int, seed: int) -> SpeedProfile:
    """The train's run over the whole route: its own line speeds, accelerations and stops.

    Every condition stops at the station, for its own dwell time. The profile starts at s = 0
    and ends at the route's end, moving at both ends.
    """
    route = world.route
    rng = np.random.default_rng([seed, 3, condition_index])
    ds = 0.25
    s = np.arange(0.0, route.length_m + ds / 2, ds)
    dwell = (11.0, 19.0, 7.0)[condition_index] + rng.uniform(-2.0, 2.0)
    accel, brake = rng.uniform(0.45, 0.7), rng.uniform(0.6, 0.9)

    # Line speed: curves limited to 0.65 m/s^2 lateral acceleration, at most 25 m/s, slower
    # through the station area; then this run's own driving and one slow stretch.
    curvature = np.abs(np.gradient(np.interp(s, route.s, route.heading), ds))
    line = np.minimum(25.0, np.sqrt(0.65 / np.maximum(curvature, 1e-6)))
    line = np.where(np.abs(s - route.station_m) < 250.0, np.minimum(line, 16.0), line)
    # Each condition has its own pace (winter drives slower) and slows down at its own place.
    pace = (1.0, 0.88, 1.06)[condition_index] * rng.uniform(0.98, 1.02)
    line *= pace * (1.0 + 0.08 * _smooth_noise(rng, len(s), 400.0 / ds))
    slow_at = rng.uniform(*((0.6, 0.85), (0.1, 0.3), (0.45, 0.6))[condition_index]) * route.length_m
    line = np.where(np.abs(s - slow_at) < rng.uniform(60.0, 140.0), line * rng.uniform(0.45, 0.7), line)

    stop = int(round(route.station_m / ds))
    cap = line.copy()
    cap[stop] = 0.0
    v = _limit_acceleration(cap, ds, accel, brake)
    t = np.concatenate([[0.0], np.cumsum(2.0 * ds / np.maximum(v[1:] + v[:-1], 1e-9))])
    # The stop's grid point appears twice: at arrival and, ``dwell`` seconds later, at departure.
    return SpeedProfile(
        t=np.concatenate([t[: stop + 1], t[stop:] + dwell]),
        s=np.concatenate([s[: stop + 1], s[stop:]]),
        v=np.concatenate([v[: stop + 1], v[stop:]]),
        stops=((float(s[stop]), float(t[stop]), float(dwell)),),
    )


# --- camera and traversal -------------------------------------------------------------------


@dataclass(frozen=True)
class CameraMount:
    """Where the camera sits on the train of one traversal (fixed for the whole traversal)."""

    lateral_m: float
    height_m: float
    yaw_rad: float
    pitch_px: float
    sway_phase: float


def _mount(condition_index: int, seed: int) -> CameraMount:
    rng = np.random.default_rng([seed, 4, condition_index])
    return CameraMount(
        lateral_m=float(rng.normal(0.0, 0.15)),
        height_m=float(_CAM_HEIGHT_M + rng.normal(0.0, 0.1)),
        yaw_rad=float(np.radians(rng.normal(0.0, 1.2))),
        pitch_px=float(rng.normal(0.0, 3.0)),
        sway_phase=float(rng.uniform(0.0, 2 * math.pi)),
    )


@dataclass(frozen=True)
class Pose:
    """Camera pose for one frame: position, heading (radians CCW from east), height, horizon row."""

    s: float
    east: float
    north: float
    heading: float
    height: float
    horizon: float


def _pose(world: World, mount: CameraMount, s: float, t: float, speed: float) -> Pose:
    route = world.route
    # Small vibration, growing with speed: pitch bounce and lateral sway of the car body.
    shake = min(speed / 20.0, 1.2)
    pitch = mount.pitch_px + shake * (0.6 * math.sin(2 * math.pi * 1.7 * t + mount.sway_phase)
                                      + 0.3 * math.sin(2 * math.pi * 4.1 * t))
    lateral = mount.lateral_m + shake * 0.03 * math.sin(2 * math.pi * 0.6 * t + 2 * mount.sway_phase)
    east, north = route.point(s, lateral)
    heading = float(np.interp(s, route.s, route.heading)) + mount.yaw_rad
    return Pose(s=float(s), east=float(east), north=float(north), heading=heading,
                height=mount.height_m, horizon=_HORIZON_ROW + pitch)


@dataclass(frozen=True)
class Traversal:
    """One traversal of the route in one condition, with its true positions.

    Per-frame arrays have shape (N,), N = ``duration_s * fps``; frame k is shown at ``k / fps``.

    Attributes
    ----------
    condition : str
    seed : int
    fps : int
    width, height : int
    duration_s : float
    times_s : ndarray of float64
    s_m : ndarray of float64
        Arc length of the camera along the route.
    speed_mps : ndarray of float64
    lat_deg, lon_deg : ndarray of float64
    t0_clock_s : float
        GPS clock time (seconds since midnight) at the video's t = 0.
    stops : tuple of (arc length m, start s, duration s)
    profile : SpeedProfile
    """

    condition: str
    seed: int
    fps: int
    width: int
    height: int
    duration_s: float
    times_s: np.ndarray
    s_m: np.ndarray
    speed_mps: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    t0_clock_s: float
    stops: tuple[tuple[float, float, float], ...]
    profile: SpeedProfile
    world: World
    mount: CameraMount

    def __len__(self) -> int:
        return len(self.times_s)

    def frame(self, index: int) -> np.ndarray:
        """Frame ``index`` as uint8 RGB of shape (height, width, 3)."""
        pose = _pose(self.world, self.mount, self.s_m[index], self.times_s[index], self.speed_mps[index])
        return _render(self.world, _look(self.condition, self.seed), pose, noise_index=index, seed=self.seed)

    def frames(self) -> Iterator[np.ndarray]:
        """All frames in order, rendered one at a time (uint8 RGB, shape (height, width, 3))."""
        for index in range(len(self)):
            yield self.frame(index)


def _t0_clock(condition_index: int, seed: int) -> float:
    rng = np.random.default_rng([seed, 5, condition_index])
    hour = (11, 12, 20)[condition_index]
    return hour * 3600 + int(rng.integers(0, 3600)) + int(rng.integers(1, 100)) / 100.0


def render_traversal(
    condition: str,
    *,
    seed: int = DEFAULT_SEED,
    duration_s: float | None = None,
    route_length_m: float = ROUTE_LENGTH_M,
) -> Traversal:
    """The traversal of the route in ``condition``: ground truth now, frames on demand.

    Parameters
    ----------
    condition : {'summer', 'winter', 'dusk'}
    seed : int
        Seed of the world and of every random choice of the traversal.
    duration_s : float, optional
        Keep only the first ``duration_s`` seconds (rounded down to whole frames); by default
        the full traversal (150-195 s, from the route's start to its end). A shortened
        traversal is an exact prefix of the full one.
    route_length_m : float
        Length of the route; the whole world changes with it.
    """
    index = _check_condition(condition)
    world = make_world(seed, float(route_length_m))
    profile = _speed_profile(world, index, seed)
    full = float(profile.t[-1])
    duration = full if duration_s is None else min(full, float(duration_s))
    if duration * FPS < 1:
        raise ValueError(f"duration_s={duration_s} gives no frame")
    n = int(math.floor(duration * FPS + 1e-9))
    times = np.arange(n) / FPS
    s = profile.position(times)
    lat, lon = _to_lat_lon(*world.route.point(s))
    return Traversal(
        condition=condition,
        seed=seed,
        fps=FPS,
        width=WIDTH,
        height=HEIGHT,
        duration_s=n / FPS,
        times_s=times,
        s_m=s,
        speed_mps=profile.speed(times),
        lat_deg=lat,
        lon_deg=lon,
        t0_clock_s=_t0_clock(index, seed),
        stops=tuple(stop for stop in profile.stops if stop[1] < n / FPS),
        profile=profile,
        world=world,
        mount=_mount(index, seed),
    )


def render_view(condition: str, s_m: float, *, seed: int = DEFAULT_SEED,
                route_length_m: float = ROUTE_LENGTH_M) -> np.ndarray:
    """The view at arc length ``s_m`` in ``condition``, with that condition's camera mount.

    Returns uint8 RGB of shape (180, 320, 3). No vibration; sensor noise as in frame 0.
    """
    index = _check_condition(condition)
    world = make_world(seed, float(route_length_m))
    pose = _pose(world, _mount(index, seed), float(s_m), 0.0, 0.0)
    return _render(world, _look(condition, seed), pose, noise_index=0, seed=seed)


# --- rendering ------------------------------------------------------------------------------

Colour = tuple[float, float, float]


def _camera(pose: Pose, east: np.ndarray, north: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward and rightward distance (metres) of world points from the camera."""
    de, dn = east - pose.east, north - pose.north
    c, s = math.cos(pose.heading), math.sin(pose.heading)
    return de * c + dn * s, de * s - dn * c


def _project(pose: Pose, east: np.ndarray, north: np.ndarray, height: np.ndarray | float) -> np.ndarray:
    """Pixel coordinates (x, y) of world points, shape (..., 2); points behind are pushed ahead."""
    forward, lateral = _camera(pose, east, north)
    forward = np.maximum(forward, 0.3)
    points = np.stack([WIDTH / 2 + _FOCAL * lateral / forward,
                       pose.horizon + _FOCAL * (pose.height - height) / forward], axis=-1)
    return np.clip(points, -30000.0, 30000.0, out=points)


def _hazed(colour: Colour, distance: float, look: _Look, gain: float = 1.0) -> Colour:
    amount = 1.0 - math.exp(-distance / look.style.haze_m)
    keep = gain * (1.0 - amount)
    haze = look.haze
    return (colour[0] * keep + haze[0] * amount, colour[1] * keep + haze[1] * amount,
            colour[2] * keep + haze[2] * amount)


def _fill(image: np.ndarray, points: np.ndarray, colour: Colour) -> None:
    """Fill a polygon given in float pixel coordinates (from :func:`_project`), anti-aliased at 1/16 pixel."""
    pts = (points * 16.0 + 0.5).astype(np.int32)
    cv2.fillPoly(image, [pts], colour, cv2.LINE_AA, 4)


def _render(world: World, look: _Look, pose: Pose, *, noise_index: int, seed: int) -> np.ndarray:
    entrance, exit_ = world.route.tunnel_m
    image = np.empty((HEIGHT, WIDTH, 3), np.uint8)
    if entrance <= pose.s < exit_:
        _tunnel_interior(image, world, look, pose, seed)
    else:
        _draw_sky(image, look, pose, seed)
        _draw_ground(image, world, look, pose, seed, headlight_m=None)
        _draw_things(image, world, look, pose, hill_face=entrance if pose.s < entrance else None)
    image = cv2.LUT(image, look.response)
    image = cv2.multiply(image, _vignette(), scale=1.0 / 255.0)
    bank = noise_index % len(look.noise_up)
    image = cv2.add(image, look.noise_up[bank])
    return cv2.subtract(image, look.noise_down[bank])


@functools.cache
def _vignette() -> np.ndarray:
    """The lens's fall-off of light towards the corners, as uint8 gains (255 = 1), shape (H, W, 3).

    It also keeps flat-shaded surfaces from being exactly uniform, as real images never are.
    """
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float64)
    radius2 = ((x + 0.5 - WIDTH / 2) / (WIDTH / 2)) ** 2 + ((y + 0.5 - HEIGHT / 2) / (WIDTH / 2)) ** 2
    gain = 1.0 - 0.2 * radius2
    return np.repeat(np.round(255.0 * gain).astype(np.uint8)[..., None], 3, axis=2)


def _draw_sky(image: np.ndarray, look: _Look, pose: Pose, seed: int) -> None:
    """Sky, mountains and hills, by azimuth; the hills and mountains are sampled in world space."""
    hills_field, mountains_field, _, _ = _terrain(seed)
    offsets = (np.arange(WIDTH, dtype=np.float64) + 0.5 - WIDTH / 2) / _FOCAL
    azimuth = pose.heading - np.arctan(offsets)
    columns = np.round(azimuth * (_PANO_WIDTH / (2 * math.pi))).astype(np.int64) % _PANO_WIDTH
    horizon = int(round(pose.horizon))
    last = min(HEIGHT, horizon + (_PANO_ROWS - _PANO_TOP))
    rows = np.clip(np.arange(last) - horizon + _PANO_TOP, 0, _PANO_ROWS - 1)
    above = (horizon - np.arange(last, dtype=np.float64))[:, None]
    layer = np.zeros((last, WIDTH), np.int64)
    for number, distance, field, cell in ((1, _MOUNTAIN_M, mountains_field, 256.0), (2, _HILL_M, hills_field, 64.0)):
        east = pose.east + distance * np.cos(azimuth)
        north = pose.north + distance * np.sin(azimuth)
        heights = ndimage.map_coordinates(field, [north / cell + 128.0, east / cell + 128.0], order=1, mode="wrap")
        layer[above < (_FOCAL * (heights - pose.height) / distance)[None, :]] = number
    flat = (layer * _PANO_ROWS + rows[:, None]) * _PANO_WIDTH + columns[None, :]
    image[:last] = np.take(look.layers.reshape(-1, 3), flat, axis=0)
    image[last:] = np.asarray(look.haze, np.uint8)


_BAND_EDGES = np.array([1.3, 2.2, 3.2, 8.0, 9.5], dtype=np.float32)  # metres from the track centre
# Material of each zone in each lateral band (track bed, ballast, shoulder, near, mid, far).
_ZONE_MATERIALS = np.array([
    [BALLAST, BALLAST, SHOULDER, MOSS, MOSS, MOSS],            # forest
    [BALLAST, BALLAST, SHOULDER, GRASS, FIELD_A, FIELD_A],     # field
    [BALLAST, BALLAST, SHOULDER, GRASS, SHORE, WATER],         # lake
    [BALLAST, BALLAST, GRAVEL, GRAVEL, GRAVEL, GRASS],         # town
    [BALLAST, BALLAST, STONE, STONE, STONE, STONE],            # rock cut
    [BALLAST, BALLAST, TUNNEL_FLOOR, TUNNEL_FLOOR, TUNNEL_FLOOR, TUNNEL_FLOOR],  # tunnel
], dtype=np.int8)


def _draw_ground(image: np.ndarray, world: World, look: _Look, pose: Pose, seed: int,
                 headlight_m: float | None) -> None:
    """The ground plane below the horizon: materials by zone and distance from the track.

    Each row is one distance ahead; the track's offset at that distance (it curves) and the
    arc length seen there come from the route itself.
    """
    _, _, fine, coarse = _terrain(seed)
    first = max(int(math.floor(pose.horizon + 0.5)) + 1, 0)
    rows = slice(first, HEIGHT)
    distance = _FOCAL * pose.height / (np.arange(first, HEIGHT) + 0.5 - pose.horizon)
    ahead = np.arange(0.0, _GROUND_VIEW_M + 2.0, 2.0)
    forward, lateral_ahead = _camera(pose, *world.route.point(pose.s + ahead))
    forward = np.maximum.accumulate(forward)  # past a sharp bend, keep the lookup monotonic
    offset = np.interp(distance, forward, lateral_ahead).astype(np.float32)
    arc = np.interp(distance, forward, pose.s + ahead)

    columns = (np.arange(WIDTH, dtype=np.float32) + 0.5 - WIDTH / 2) / _FOCAL
    lateral = columns[None, :] * distance.astype(np.float32)[:, None] - offset[:, None]
    across = np.abs(lateral)
    route_index = np.clip(np.round(arc - world.route.s[0]).astype(np.int64), 0, len(world.route.s) - 1)
    zone = np.take(world.zones.ravel(), (lateral > 0) * world.zones.shape[1] + route_index[:, None])
    band = np.searchsorted(_BAND_EDGES, across)
    material = np.take(_ZONE_MATERIALS.ravel(), zone * _ZONE_MATERIALS.shape[1] + band)
    stripes = (material == FIELD_A) & ((across * (1.0 / 3.5)).astype(np.int32) & 1).astype(bool)
    material[stripes] = FIELD_B

    fine_rows = (np.floor(arc * 16.0).astype(np.int64) & 511)[:, None] * 512
    coarse_rows = (np.floor(arc * 0.7).astype(np.int64) & 255)[:, None] * 256
    texture = np.take(fine.ravel(), fine_rows + (np.floor(lateral * 16.0).astype(np.int64) & 511))
    texture *= np.exp(-distance / 20.0).astype(np.float32)[:, None]
    coarse_texture = np.take(coarse.ravel(), coarse_rows + (np.floor(lateral * 0.7).astype(np.int64) & 255))
    coarse_texture *= np.exp(-distance / 260.0).astype(np.float32)[:, None]
    texture += coarse_texture
    # Sleepers under the rails (their average where a row spans several), then the rails,
    # at least half a pixel wide, as mixtures by how much of the pixel they cover.
    footprint = distance ** 2 / (_FOCAL * pose.height)
    on_sleeper = (arc / _SLEEPER_SPACING_M) % 1.0 < 0.4
    bed = np.where(footprint < 0.25, np.where(on_sleeper, SLEEPER, BALLAST), BED).astype(np.int8)
    material = np.where(across < 1.25, bed[:, None], material)
    half = np.maximum(0.036, 0.55 * distance / _FOCAL).astype(np.float32)
    coverage = 0.036 / half
    rail = np.where(coverage > 0.66, RAIL, np.where(coverage > 0.33, RAIL_HALF, RAIL_FIFTH)).astype(np.int8)
    material = np.where(np.abs(across - _RAIL_HALF_GAUGE_M) < half[:, None], rail[:, None], material)

    shade = np.take(look.texture_amp, material)
    shade *= texture
    shade += 1.0
    if headlight_m is None:
        amount = (1.0 - np.exp(-distance / look.style.haze_m)).astype(np.float32)
        amount[distance > _GROUND_VIEW_M] = 1.0
        shade *= (1.0 - amount)[:, None]
        offset_colour = np.asarray(look.haze, np.float32) * amount[:, None]
    else:
        shade *= np.exp(-distance / headlight_m).astype(np.float32)[:, None]
        offset_colour = np.zeros((len(distance), 3), np.float32)
    colour = np.take(look.ground, material, axis=0)
    colour *= shade[..., None]
    colour += offset_colour[:, None, :]
    np.clip(colour, 0.0, 255.0, out=colour)
    image[rows] = colour.astype(np.uint8)


def _light(look: _Look, normal_heading: float) -> float:
    if look.style.sun_azimuth_deg is None:
        return 0.95
    sun = math.radians(90.0 - look.style.sun_azimuth_deg)  # compass bearing to CCW-from-east
    return 0.72 + 0.4 * max(0.0, math.cos(normal_heading - sun))


# Per kind: smallest height in pixels still drawn (thin things need more), and the distance
# beyond which it is not drawn (trees far away merge with the forest edge behind them).
_MIN_PIXELS = np.array([3.0, 3.0, 6.0, 6.0, 4.0, 6.0, 3.0, 2.0])
_MAX_DISTANCE_M = np.array([260.0, 300.0, 250.0, 250.0, 150.0, 300.0, 150.0, _VIEW_M])


def _draw_things(image: np.ndarray, world: World, look: _Look, pose: Pose, hill_face: float | None) -> None:
    """Ribbons and objects, far to near; beyond ``hill_face`` (the tunnel's hillside) nothing."""
    route = world.route
    stop = pose.s + _VIEW_M if hill_face is None else min(pose.s + _VIEW_M, hill_face)
    items: list[tuple[float, int, Any]] = []

    for number in np.flatnonzero((world.ribbon_ends > pose.s + 0.5) & (world.ribbon_starts < stop)).tolist():
        ribbon = world.ribbons[number]
        first, last = np.searchsorted(ribbon.v, [pose.s + 0.5, stop])
        if last - first < 2:
            continue
        edge_a, edge_b, distance = _ribbon_edges(world, ribbon, slice(first, last), pose)
        colour = look.colours[ribbon.colour]
        base = (colour[0] * ribbon.tint, colour[1] * ribbon.tint, colour[2] * ribbon.tint)
        # Chunks of 8 segments, so that each sorts among the objects by its own distance.
        for start in range(0, len(distance) - 1, 8):
            chunk = slice(start, start + 9)
            middle = float(distance[min(start + 4, len(distance) - 1)])
            polygon = np.concatenate([edge_a[chunk], edge_b[chunk][::-1]])
            items.append((middle, 0, (polygon, _hazed(base, middle, look))))

    first, last = np.searchsorted(world.v, [pose.s - 30.0, stop])
    index = np.arange(first, last)
    forward, lateral = _camera(pose, *route.point(world.v[index], world.lateral[index]))
    scale = _FOCAL / np.maximum(forward, 1e-3)
    kind = world.kind[index]
    visible = ((forward > 2.0) & (forward < _MAX_DISTANCE_M[kind]) & (np.abs(lateral) * scale < WIDTH)
               & (world.height[index] * scale > _MIN_PIXELS[kind]))
    distance = np.hypot(forward, lateral)
    is_house = kind == HOUSE
    for i, d, f, l in zip(index[visible & ~is_house].tolist(), distance[visible & ~is_house].tolist(),
                          forward[visible & ~is_house].tolist(), lateral[visible & ~is_house].tolist()):
        items.append((d, 1, (i, f, l)))
    houses = index[visible & is_house]
    corners = world.house_corners[world.house[houses]]
    points = _project(pose, corners[..., 0], corners[..., 1], corners[..., 2])
    for i, d, house_points in zip(houses.tolist(), distance[visible & is_house].tolist(), points):
        items.append((d, 3, (i, house_points)))

    if hill_face is not None and pose.s + _VIEW_M > hill_face:
        items.append((hill_face - pose.s + 1.0, 2, None))

    items.sort(key=_distance_key, reverse=True)
    for distance, what, payload in items:
        if what == 0:
            _fill(image, *payload)
        elif what == 1:
            _draw_object(image, world, look, pose, *payload, distance)
        elif what == 3:
            _draw_house(image, world, look, pose, *payload, distance)
        else:
            _draw_hill_face(image, world, look, pose, hill_face)
    _draw_wires(image, world, look, pose, stop)


def _ribbon_edges(world: World, ribbon: Ribbon, part: slice, pose: Pose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixel coordinates of a ribbon's two edges, shape (K, 2) each, and distances of edge a (K,)."""
    cam_c, cam_s = math.cos(pose.heading), math.sin(pose.heading)
    edges, distance = [], None
    for east, north, height in ((ribbon.east_a[part], ribbon.north_a[part], ribbon.height_a[part]),
                                (ribbon.east_b[part], ribbon.north_b[part], ribbon.height_b[part])):
        de, dn = east - pose.east, north - pose.north
        forward = de * cam_c + dn * cam_s
        lateral = de * cam_s - dn * cam_c
        if distance is None:
            distance = np.hypot(forward, lateral)
        ahead = np.maximum(forward, 0.3)
        points = np.stack([WIDTH / 2 + _FOCAL * lateral / ahead,
                           pose.horizon + _FOCAL * (pose.height - height) / ahead], axis=-1)
        edges.append(np.clip(points, -30000.0, 30000.0, out=points))
    return edges[0], edges[1], distance


def _distance_key(item: tuple[float, int, Any]) -> float:
    return item[0]


# Outline of a spruce in units of (half width, height), clockwise from the top.
_SPRUCE = ((0.0, 1.0), (0.35, 0.72), (0.18, 0.74), (0.62, 0.46), (0.35, 0.48), (1.0, 0.12),
                    (0.12, 0.12), (0.12, 0.0), (-0.12, 0.0), (-0.12, 0.12), (-1.0, 0.12), (-0.35, 0.48),
                    (-0.62, 0.46), (-0.18, 0.74), (-0.35, 0.72))
_SPRUCE_HALF = np.array([point for point in _SPRUCE if point[0] >= 0.0] + [(0.0, 0.0)])
_SPRUCE = np.array(_SPRUCE)
_BOX = np.array([(-1.0, 0.0), (1.0, 0.0), (1.0, 1.0), (-1.0, 1.0)])
# Tips of a bare birch's main branches, in units of its height from the trunk's foot.
_BRANCHES = ((-0.26, 0.78), (-0.12, 0.95), (0.05, 0.98), (0.2, 0.86), (0.27, 0.66), (-0.24, 0.58))


def _fill_shape(image: np.ndarray, shape: np.ndarray, x: float, y: float, width: float, height: float,
                colour: Colour) -> None:
    """Fill ``shape`` (unit outline, (n, 2), y up) scaled by ``width`` and ``height`` pixels at (x, y)."""
    pts = (shape * (width * 16.0, -height * 16.0) + (x * 16.0 + 0.5, y * 16.0 + 0.5)).astype(np.int32)
    cv2.fillPoly(image, [pts], colour, cv2.LINE_AA, 4)


def _rect(image: np.ndarray, x: float, y: float, half: float, bottom: float, top: float, colour: Colour) -> None:
    """Fill the upright rectangle x +- half, from ``bottom`` to ``top`` pixels above row y."""
    _fill_shape(image, _BOX, x, y - bottom, half, top - bottom, colour)


def _ellipse(image: np.ndarray, x: float, y: float, half_x: float, half_y: float, colour: Colour,
             start: float = 0.0, end: float = 360.0) -> None:
    axes = (max(int(half_x * 16.0 + 0.5), 6), max(int(half_y * 16.0 + 0.5), 6))
    cv2.ellipse(image, (int(x * 16.0 + 0.5), int(y * 16.0 + 0.5)), axes, 0.0, start, end, colour, -1, cv2.LINE_AA, 4)




def _draw_object(image: np.ndarray, world: World, look: _Look, pose: Pose, i: int, forward: float,
                 lateral: float, distance: float) -> None:
    """Object ``i`` (not a house) as an upright billboard, ``forward`` and ``lateral`` metres away."""
    kind = world.kind[i]
    scale = _FOCAL / forward
    x = WIDTH / 2 + lateral * scale
    y = pose.horizon + pose.height * scale
    height, tint = float(world.height[i]) * scale, float(world.tint[i])
    colours = look.colours
    if kind == SPRUCE:
        half = float(world.width[i]) * scale / 2
        _fill_shape(image, _SPRUCE, x, y, half, height, _hazed(colours["spruce"], distance, look, tint))
        if look.style.sun_azimuth_deg is not None and height > 20.0:
            sun = math.radians(90.0 - look.style.sun_azimuth_deg)
            side = -1.0 if math.sin(sun - pose.heading) < 0.0 else 1.0  # the half turned away from the sun
            _fill_shape(image, _SPRUCE_HALF, x, y, side * half, height,
                        _hazed(colours["spruce"], distance, look, tint * 0.7))
    elif kind == BIRCH:
        trunk = max(0.12 * scale, 0.6)
        _rect(image, x, y, trunk, 0.0, height * 0.8, _hazed(colours["birch_trunk"], distance, look, tint))
        crown = _hazed(colours["birch_crown"], distance, look, tint)
        if look.style.leaves:
            _ellipse(image, x, y - height * 0.62, float(world.width[i]) * scale / 2, height * 0.36, crown)
        else:  # bare branches
            fork = (int(x * 16.0 + 0.5), int((y - height * 0.45) * 16.0 + 0.5))
            for dx, dy in _BRANCHES:
                tip = (int((x + dx * height) * 16.0 + 0.5), int((y - dy * height) * 16.0 + 0.5))
                cv2.line(image, fork, tip, crown, 1, cv2.LINE_AA, 4)
    elif kind in (POLE, LAMP, SIGNAL):
        pole = _hazed(colours["pole" if kind == POLE else "lamp"], distance, look, tint)
        _rect(image, x, y, max(0.13 * scale, 0.5), 0.0, height, pole)
        if kind == POLE:
            _rect(image, x, y, 0.7 * scale, height * 0.94, height * 0.97, pole)
        else:  # the lamp's or signal's light: a larger, unhazed glow when lights are on
            radius = max(0.25 * scale, 0.8) * (2.2 if look.style.lights else 1.0)
            light = colours["light" if kind == LAMP else "signal"]
            if not look.style.lights:
                light = _hazed(light, distance, look)
            _ellipse(image, x, y - height, radius, radius, light)
    elif kind == SIGN:
        _rect(image, x, y, max(0.04 * scale, 0.5), 0.0, height, _hazed(colours["pole"], distance, look))
        _rect(image, x, y, float(world.width[i]) * scale / 2, height - 0.6 * scale, height,
              _hazed(colours["sign"], distance, look))
    elif kind == BOULDER:
        _ellipse(image, x, y, height * 0.8, height, _hazed(colours["boulder"], distance, look, tint), 180.0, 360.0)


def _house_corners(route: Route, v: np.ndarray, lateral: np.ndarray, houses: np.ndarray) -> np.ndarray:
    """World points of each house, shape (n, 10, 3) as (east, north, height).

    Points 0-3 are the foot of the walls at (-L/2, left), (+L/2, left), (+L/2, right),
    (-L/2, right) seen along the track; 4-7 the eaves above them; 8-9 the ridge's ends.
    """
    length, depth, wall, roof = (houses[:, k][:, None] for k in range(4))
    along = np.array([-0.5, 0.5, 0.5, -0.5] * 2 + [-0.5, 0.5]) * length
    across = np.array([-0.5, -0.5, 0.5, 0.5] * 2 + [0.0, 0.0]) * depth
    height = np.concatenate([np.zeros_like(wall).repeat(4, 1), wall.repeat(4, 1), (wall + roof).repeat(2, 1)], 1)
    heading = np.interp(v, route.s, route.heading)[:, None]
    east, north = route.point(v, lateral)
    east = east[:, None] + along * np.cos(heading) + across * np.sin(heading)
    north = north[:, None] + along * np.sin(heading) - across * np.cos(heading)
    return np.stack([east, north, height], axis=-1)


# Faces of a house: corner indices, and the direction of the outward normal relative to the
# house's heading (radians): the two long walls, the two gable ends, the two roof slopes.
_WALLS = (((0, 1, 5, 4), math.pi / 2), ((2, 3, 7, 6), -math.pi / 2))
_GABLES = (((1, 2, 6, 9, 5), 0.0), ((3, 0, 4, 8, 7), math.pi))
_ROOFS = (((4, 5, 9, 8), math.pi / 2), ((6, 7, 8, 9), -math.pi / 2))


def _draw_house(image: np.ndarray, world: World, look: _Look, pose: Pose, i: int, points: np.ndarray,
                distance: float) -> None:
    """A box with a gable roof, its ridge parallel to the track; only faces turned to the camera.

    ``points`` are the pixel coordinates of the house's corners, shape (10, 2).
    """
    house = world.house[i]
    wall_colour, roof_colour = look.colours[f"wall{world.variant[i]}"], look.colours["roof"]
    tint = float(world.tint[i])
    heading = float(world.house_heading[house])
    centre = world.house_corners[house, 8:10, :2].mean(axis=0)
    to_camera_e, to_camera_n = pose.east - float(centre[0]), pose.north - float(centre[1])
    fixed = (points * 16.0 + 0.5).astype(np.int32)

    def draw(face: tuple[tuple[int, ...], float], colour: Colour) -> bool:
        normal = heading + face[1]
        if to_camera_e * math.cos(normal) + to_camera_n * math.sin(normal) <= 0.0:
            return False
        shade = _hazed(colour, distance, look, tint * _light(look, normal))
        cv2.fillPoly(image, [fixed[list(face[0])]], shade, cv2.LINE_AA, 4)
        return True

    small = points[4, 1] - points[0, 1] > -8.0  # walls under 8 pixels: long wall and roof only
    for wall, roof in zip(_WALLS, _ROOFS):
        if draw(wall, wall_colour):
            if points[4, 1] - points[0, 1] < -12.0:
                _draw_windows(image, look, points[list(wall[0])], distance, tint)
            if small:
                draw(roof, roof_colour)
                return
    for gable in _GABLES:
        draw(gable, wall_colour)
    for roof in _ROOFS:
        draw(roof, roof_colour)


def _draw_windows(image: np.ndarray, look: _Look, wall: np.ndarray, distance: float, tint: float) -> None:
    """Three windows on a wall given by its pixel corners (foot a, foot b, top b, top a), shape (4, 2)."""
    window = look.colours["window"]
    if not look.style.lights:
        window = _hazed(window, distance, look, tint)
    foot_a, foot_b, top_b, top_a = wall
    for centre in (0.22, 0.5, 0.78):
        corners = []
        for du, dv in ((-0.07, 0.35), (0.07, 0.35), (0.07, 0.75), (-0.07, 0.75)):
            foot = foot_a + (foot_b - foot_a) * (centre + du)
            top = top_a + (top_b - top_a) * (centre + du)
            corners.append(foot + (top - foot) * dv)
        cv2.fillPoly(image, [(np.array(corners) * 16.0 + 0.5).astype(np.int32)], window, cv2.LINE_AA, 4)


def _draw_hill_face(image: np.ndarray, world: World, look: _Look, pose: Pose, entrance: float) -> None:
    """The hillside the tunnel enters, with its portal: it hides everything beyond the entrance."""
    across = np.linspace(-700.0, 700.0, 57)
    height = 8.0 + 34.0 * np.exp(-(across / 160.0) ** 2) + 10.0 * np.exp(-((across - 90.0) / 60.0) ** 2)
    height[[0, -1]] = -5.0
    distance = max(entrance - pose.s, 1.0)
    _fill(image, _project(pose, *world.route.point(entrance, across), height),
          _hazed(look.colours["hill_face"], distance, look))
    _draw_arch(image, world, pose, entrance, 3.1, 7.4, _hazed(look.colours["portal"], distance, look))
    _draw_arch(image, world, pose, entrance, 2.6, 6.6, look.colours["hole"])


def _draw_arch(image: np.ndarray, world: World, pose: Pose, v: float, half: float, top: float,
               colour: Colour) -> None:
    angle = np.linspace(0.0, math.pi, 13)
    across = np.concatenate([[half], half * np.cos(angle), [-half]])
    height = np.concatenate([[-0.3], top - half + half * np.sin(angle), [-0.3]])
    _fill(image, _project(pose, *world.route.point(v, across), height), colour)


def _draw_wires(image: np.ndarray, world: World, look: _Look, pose: Pose, stop: float) -> None:
    first, last = np.searchsorted(world.v, [pose.s + 1.0, min(stop, pose.s + 250.0)])
    poles = world.v[first:last][world.kind[first:last] == POLE]
    if len(poles) == 0:
        return
    v = np.concatenate([[pose.s + 1.0], poles])
    points = _project(pose, *world.route.point(v, world.pole_side), 7.5 * 0.955)
    pts = (np.clip(points, -30000.0, 30000.0) * 16.0 + 0.5).astype(np.int32)
    cv2.polylines(image, [pts], False, look.colours["wire"], 1, cv2.LINE_AA, 4)


def _tunnel_interior(image: np.ndarray, world: World, look: _Look, pose: Pose, seed: int) -> None:
    """Inside the tunnel: near-black, the track lit by the headlights, the exit a bright arch."""
    image[:] = 6
    _draw_ground(image, world, look, pose, seed, headlight_m=14.0)
    exit_ = world.route.tunnel_m[1]
    if exit_ - pose.s < _VIEW_M:
        sky, grass = look.style.sky_horizon, look.style.ground[GRASS]
        daylight = tuple(0.5 * (a + b) for a, b in zip(sky, grass))
        _draw_arch(image, world, pose, exit_, 2.6, 6.6, _hazed(daylight, exit_ - pose.s, look))


# --- GPS log --------------------------------------------------------------------------------

_GPS_WALK_M, _GPS_WHITE_M = 2.2, 0.6
GPS_SIGMA_M = math.hypot(_GPS_WALK_M, _GPS_WHITE_M)  # standard deviation of the error per axis


def gps_log(traversal: Traversal, *, margin_s: float = 4.0) -> pd.DataFrame:
    """The traversal's GPS log at 1 Hz of GPS clock time, in NRK's integer format.

    Columns: ``tid`` (HHMMSScc time of day), ``lat``/``lon`` (1e-5 degree), ``speed``
    (0.01 knot), ``course`` (0.01 degree, clockwise from north), ``alt`` (cm), as in NRK's
    Nordland logs. Fixes carry a few metres of correlated noise; some seconds are missing,
    and no fix is reported in the tunnel nor for a few seconds after it (reacquisition).
    While the train stands still the receiver holds its last fix, as NRK's receiver does.
    The log covers the video with ``margin_s`` seconds before and after.
    """
    index = CONDITIONS.index(traversal.condition)
    rng = np.random.default_rng([traversal.seed, 6, index])
    world, profile = traversal.world, traversal.profile
    clock0 = traversal.t0_clock_s
    clock = np.arange(math.ceil(clock0 - margin_s), math.floor(clock0 + traversal.duration_s + margin_s) + 1.0)
    t = clock - clock0
    s = profile.position(t)
    speed = np.where((t >= profile.t[0]) & (t <= profile.t[-1]), profile.speed(t),
                     np.where(t < profile.t[0], profile.v[0], profile.v[-1]))

    # Error per axis: a random walk pulled back to zero over ~25 s, plus white noise.
    rho = math.exp(-1.0 / 25.0)
    walk = np.zeros((len(t), 3))
    for k in range(1, len(t)):
        walk[k] = rho * walk[k - 1] + math.sqrt(1 - rho ** 2) * rng.standard_normal(3)
    east, north = world.route.point(s)
    east = east + _GPS_WALK_M * walk[:, 0] + _GPS_WHITE_M * rng.standard_normal(len(t))
    north = north + _GPS_WALK_M * walk[:, 1] + _GPS_WHITE_M * rng.standard_normal(len(t))
    alt = np.interp(s, world.route.s, world.route.alt) + 4.0 * walk[:, 2]
    heading = np.interp(s, world.route.s, world.route.heading)
    course = (90.0 - np.degrees(heading) + rng.normal(0.0, 0.6, len(t))) % 360.0
    knots = np.maximum(speed + rng.normal(0.0, 0.06, len(t)), 0.0) / _KNOT_MPS
    lat, lon = _to_lat_lon(east, north)

    still = speed < 0.3
    for k in np.flatnonzero(still):
        if k > 0:
            lat[k], lon[k], course[k], alt[k] = lat[k - 1], lon[k - 1], course[k - 1], alt[k - 1]
    knots[still] = 0.0

    keep = rng.random(len(t)) > 0.03
    entrance, exit_ = world.route.tunnel_m
    in_tunnel = s >= entrance
    after = np.flatnonzero(s >= exit_)
    reacquired = t[after[0]] + rng.uniform(2.0, 4.0) if len(after) else np.inf
    keep &= ~(in_tunnel & (t < reacquired))

    table = pd.DataFrame({
        "tid": [_tid(c) for c in clock[keep]],
        "lat": np.round(lat[keep] * 1e5).astype(np.int64),
        "lon": np.round(lon[keep] * 1e5).astype(np.int64),
        "speed": np.round(knots[keep] * 100).astype(np.int64),
        "course": np.round(course[keep] * 100).astype(np.int64) % 36000,
        "alt": np.round(alt[keep] * 100).astype(np.int64),
    })
    return table


def _tid(clock_s: float) -> int:
    centis = int(round(clock_s * 100)) % (24 * 360000)
    hours, rest = divmod(centis, 360000)
    minutes, rest = divmod(rest, 6000)
    seconds, cc = divmod(rest, 100)
    return ((hours * 100 + minutes) * 100 + seconds) * 100 + cc


def clock_text(clock_s: float) -> str:
    """``HH:MM:SS.cc`` of a time of day in seconds since midnight."""
    tid = _tid(clock_s)
    return f"{tid // 1000000:02d}:{tid // 10000 % 100:02d}:{tid // 100 % 100:02d}.{tid % 100:02d}"


def gps_csv_text(table: pd.DataFrame) -> str:
    """NRK's CSV text of a GPS log table: header line, integers, ``\\n`` line ends."""
    lines = ["tid,lat,lon,speed,course,alt"]
    lines += [",".join(str(int(value)) for value in row) for row in table.itertuples(index=False)]
    return "\n".join(lines) + "\n"


# --- writing the dataset --------------------------------------------------------------------

_X264 = {"vcodec": "libx264", "pix_fmt": "yuv420p", "preset": "superfast", "crf": 28, "g": 50,
         "threads": 1, "fflags": "+bitexact", "flags:v": "+bitexact", "map_metadata": -1}


def write_video(traversal: Traversal, path: str | Path) -> int:
    """Encode the traversal's frames to ``path`` (H.264 MP4, 25 fps) atomically; return the frame count.

    Frames are piped to FFmpeg as rawvideo rgb24 one at a time; the encoder runs single-threaded
    with bit-exact flags, so the file is byte-identical across runs.
    """
    with atomic_path(path) as tmp:
        stream = ffmpeg.input("pipe:", format="rawvideo", pix_fmt="rgb24", s=f"{traversal.width}x{traversal.height}",
                              framerate=traversal.fps)
        stream = ffmpeg.output(stream, str(tmp), **_X264).global_args("-hide_banner", "-nostats", "-loglevel", "error")
        process = ffmpeg.run_async(stream, cmd=imageio_ffmpeg.get_ffmpeg_exe(), pipe_stdin=True, pipe_stderr=True,
                                   overwrite_output=True)
        errors: list[bytes] = []
        drain = threading.Thread(target=_read_all, args=(process.stderr, errors), daemon=True)
        drain.start()
        count = 0
        try:
            for frame in traversal.frames():
                process.stdin.write(frame.tobytes())
                count += 1
            process.stdin.close()
        except BaseException:
            process.kill()
            process.wait()
            raise
        code = process.wait()
        drain.join()
        if code != 0:
            raise RuntimeError(f"ffmpeg failed writing {path}: {b''.join(errors).decode(errors='replace')}")
    return count


def _read_all(pipe: Any, into: list[bytes]) -> None:
    into.append(pipe.read())


def recommended_radius_m(traversals: list[Traversal]) -> float:
    """Ground-truth radius for 1 fps frames: half the widest 1 s step of any traversal plus
    three standard deviations of the difference of two GPS positions, rounded up to 5 m.

    With it, every 1 fps query has a database frame within the radius.
    """
    widest = max(float(np.max(np.diff(t.profile.position(np.arange(0.0, t.duration_s, 1.0))))) for t in traversals)
    return float(5.0 * math.ceil((widest / 2.0 + 3.0 * math.sqrt(2.0) * GPS_SIGMA_M) / 5.0))


#: The training traversal: another world (the seed plus one), so other places, on a shorter route
#: in summer, rendered on its own (``generate_embedded_dataset(training=True)``); no case uses it,
#: and adapters that learn (vocabularies, codebooks, clusters) learn from it (the embedded
#: benchmark's ``training``).
TRAINING = "training"
TRAINING_CONDITION = "summer"
TRAINING_ROUTE_M = 1500.0


def _traversal_named(name: str, *, seed: int, duration_s: float | None) -> Traversal:
    if name == TRAINING:
        return render_traversal(TRAINING_CONDITION, seed=seed + 1, duration_s=duration_s,
                                route_length_m=TRAINING_ROUTE_M)
    return render_traversal(name, seed=seed, duration_s=duration_s)


def _write_condition(name: str, *, seed: int, duration_s: float | None, out_dir: Path) -> tuple[int, pd.DataFrame]:
    """Render one traversal's video and GPS log into ``out_dir``: (frames written, the log)."""
    traversal = _traversal_named(name, seed=seed, duration_s=duration_s)
    frames = write_video(traversal, out_dir / f"{name}.mp4")
    log = gps_log(traversal)
    write_text(gps_csv_text(log), out_dir / f"{name}.gps.csv")
    return frames, log


def generate_embedded_dataset(out_dir: str | Path, *, seed: int = DEFAULT_SEED,
                              duration_s: float | None = None, workers: int = 1,
                              training: bool = False) -> dict[str, Any]:
    """Write the embedded dataset to ``out_dir``; return its card (also ``dataset.json``).

    For each condition: ``{condition}.mp4`` (H.264, 25 fps, 320x180) and
    ``{condition}.gps.csv`` (NRK format, 1 Hz). ``dataset.json`` is written last; every file is
    written atomically, so an interrupted run leaves no partial file. ``duration_s`` shortens
    every traversal to its first seconds (for quick tests); by default each runs the full route.
    ``workers`` processes render the conditions side by side; each condition's files are the same
    whatever their number (every random choice is seeded per condition, the encoder is bit-exact).

    With ``training``, write instead the training traversal (:data:`TRAINING`: another world, the
    seed plus one) as ``training.mp4``, ``training.gps.csv`` and its card ``training.json``.
    """
    out_dir = Path(out_dir)
    names = (TRAINING,) if training else CONDITIONS
    card_path = out_dir / ("training.json" if training else "dataset.json")
    card_path.unlink(missing_ok=True)  # until the new card is written, the folder is not a dataset
    traversals = [_traversal_named(name, seed=seed, duration_s=duration_s) for name in names]
    write = functools.partial(_write_condition, seed=seed, duration_s=duration_s, out_dir=out_dir)
    if workers > 1 and len(names) > 1:
        with ProcessPoolExecutor(max_workers=min(workers, len(names))) as pool:
            written = dict(zip(names, pool.map(write, names)))
    else:
        written = {name: write(name) for name in names}
    route = traversals[0].world.route
    card: dict[str, Any] = {
        "name": "placebench-embedded-training" if training else "placebench-embedded",
        "generator": "placebench.embedded.synth",
        "generator_version": GENERATOR_VERSION,
        "seed": seed,
        **({"training": {"condition": TRAINING_CONDITION, "world_seed": seed + 1}} if training else {}),
        "conditions": [TRAINING_CONDITION] if training else list(CONDITIONS),
        "fps": FPS,
        "width": WIDTH,
        "height": HEIGHT,
        "encoding": {key: _X264[key] for key in ("vcodec", "pix_fmt", "preset", "crf", "g")},
        # The files are byte-identical across runs with these versions (checksums below).
        "environment": {"ffmpeg": imageio_ffmpeg.get_ffmpeg_version(), "numpy": np.__version__,
                        "opencv": cv2.__version__},
        "route": {
            "length_m": route.length_m,
            "start_lat": ORIGIN_LAT,
            "start_lon": ORIGIN_LON,
            "station_m": route.station_m,
            "tunnel_m": list(route.tunnel_m),
        },
        "ground_truth_radius_m": recommended_radius_m(traversals),
        "gps_format": {"tid": "HHMMSScc", "lat": "1e-5 degree", "lon": "1e-5 degree", "speed": "0.01 knot",
                       "course": "0.01 degree from north", "alt": "cm"},
        "traversals": {},
        "sha256": {},
    }
    for name, traversal in zip(names, traversals):
        frames, log = written[name]
        clock = pd.Series(log["tid"]).map(_tid_seconds).to_numpy()
        gaps = np.diff(clock)
        card["traversals"][name] = {
            "video": f"{name}.mp4",
            "gps": f"{name}.gps.csv",
            "frames": frames,
            "duration_s": traversal.duration_s,
            "t0_clock_s": traversal.t0_clock_s,
            "t0_clock": clock_text(traversal.t0_clock_s),
            "distance_m": float(traversal.s_m[-1] - traversal.s_m[0]),
            "stops": [{"at_m": a, "start_s": b, "duration_s": c} for a, b, c in traversal.stops],
            "gps_fixes": int(len(log)),
            "gps_longest_gap_s": float(gaps.max()) if len(gaps) else 0.0,
        }
        for file in (f"{name}.mp4", f"{name}.gps.csv"):
            card["sha256"][file] = sha256_file(out_dir / file)
    write_json(card, card_path)
    return card


def _tid_seconds(tid: int) -> float:
    hours, rest = divmod(int(tid), 1000000)
    minutes, rest = divmod(rest, 10000)
    seconds, cc = divmod(rest, 100)
    return hours * 3600 + minutes * 60 + seconds + cc / 100
