"""The observer of the OGC perspective-view services, and the sun.

Conventions (deegree3 WPVS ``GetView``; the OGC WTS 0.3.2 draft differs where noted):

* Frame: **landscape-local metres**. ``x`` runs east from the landscape's western edge, ``y``
  north from its southern edge (the lower-left corner of the grid is (0, 0)), ``z`` is metres
  above sea level, as in the DEM. Cell (r, c) has its centre at
  ``((c + 0.5) * cellsize, (rows - r - 0.5) * cellsize)``.
* ``poi``: the point the observer looks at. Default: the landscape centre on the terrain;
  a ``poi`` without ``z`` is put on the terrain.
* ``yaw``: direction of view, degrees clockwise from north (0 looks north, 90 east). The
  observer stands ``distance`` metres from the POI on the opposite side. Any value, taken
  modulo 360.
* ``pitch``: degrees, -90..90; **positive puts the observer above the POI, looking down**
  (deegree3's ViewFrustum: eye height = sin(pitch) * distance; 90 is straight down, with north
  up in the image at yaw 0). Viewers that tilt the line of sight count looking down as
  negative; we follow deegree3. Default 20: the horizon and some sky in view.
* ``distance``: metres from observer to POI, > 0. Default: near enough that the landscape fills
  the bottom of the image (or, looking steeply down, all of it in view).
* The observer never stands under the terrain: an eye that would (a negative pitch, a ridge
  between observer and POI) is raised to 2 m above the ground there, still looking at the POI.
* ``aov``: the **full vertical angle of view**, degrees, 0 < aov < 180 (deegree3 passes it
  to its frustum as fovy). WTS 0.3.2 calls it the "breadth of landscape", i.e. horizontal;
  we follow deegree3. The horizontal angle follows from width / height.
* ``roll``: degrees the camera turns about its line of sight, positive clockwise as the
  observer sees it (the landscape then turns counter-clockwise in the image); modulo 360.
* ``datetime``: ISO 8601. With a UTC offset (or ``Z``) it is that instant; without one it is
  local mean solar time at the landscape's longitude (12:00 = the sun near the south).
  The sun is placed for the landscape's lat/lon; below the horizon the view is lit as dusk.
  Default 2025-06-21T15:00 (deegree3's default is an equinox noon, which lights the usual
  northward view from behind and flattens the relief).
* ``background``: a hex colour replacing the sky (and what haze fades to); default the style's
  sky (blue in the realistic style, bare paper in the schematic one).
* ``antialias``: edges smoothed (default); false gives raw pixels, each the colour of the one
  surface drawn there (for clients that classify pixels by colour).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from ..errors import InputError

MIN_SIZE, MAX_SIZE = 16, 4096
#: Image file suffixes (and format aliases) and the format each names.
IMAGE_SUFFIXES = {"jpg": "jpeg", "jpeg": "jpeg", "png": "png"}
MAX_DISTANCE = 200_000.0
#: Midsummer afternoon: the sun in the south-west, high enough for colour, low enough for relief.
DEFAULT_DATETIME = "2025-06-21T15:00:00"
#: Lowest sun used for lighting; a sun below it (dusk, night) lights the view as dusk.
MIN_SUN_ELEVATION = 4.0


class POI(BaseModel):
    """Point of interest in landscape-local metres (see the module docstring)."""
    model_config = ConfigDict(extra="forbid", frozen=True)
    x: float = Field(allow_inf_nan=False)
    y: float = Field(allow_inf_nan=False)
    z: float | None = Field(None, allow_inf_nan=False, ge=-1000, le=10000)


class ViewParams(BaseModel):
    """One perspective view: observer, image and options. See the module docstring."""
    model_config = ConfigDict(extra="forbid", frozen=True)

    style: Literal["realistic", "schematic"] = "realistic"
    poi: POI | None = None
    yaw: float = Field(0.0, allow_inf_nan=False, description="degrees clockwise from north")
    pitch: float = Field(20.0, ge=-90, le=90, allow_inf_nan=False, description="degrees, positive looks down")
    distance: float | None = Field(None, gt=0, le=MAX_DISTANCE, allow_inf_nan=False,
                                   description="metres to the POI")
    aov: float = Field(45.0, gt=0, lt=180, allow_inf_nan=False,
                       description="full vertical angle of view, degrees")
    roll: float = Field(0.0, allow_inf_nan=False, description="degrees, clockwise")
    width: int = Field(1024, ge=MIN_SIZE, le=MAX_SIZE)
    height: int = Field(768, ge=MIN_SIZE, le=MAX_SIZE)
    background: str | None = Field(None, description="hex colour of the sky; default the style's sky")
    datetime: str = Field(DEFAULT_DATETIME, description="ISO 8601; sets the sun")
    format: Literal["jpeg", "png"] = "jpeg"
    quality: int = Field(88, ge=1, le=100, description="JPEG quality")
    highlight: bool = False
    legend: bool = False
    antialias: bool = Field(True, description="smooth edges; false: every pixel one surface's colour")

    @field_validator("poi", mode="before")
    @classmethod
    def _poi_forms(cls, v: Any):
        """Also accept the KVP form "x,y[,z]" and an (x, y[, z]) sequence."""
        if isinstance(v, (str, list, tuple)):
            xyz = poi_values(v)
            return {"x": xyz[0], "y": xyz[1], "z": xyz[2] if len(xyz) == 3 else None}
        return v

    @field_validator("format", mode="before")
    @classmethod
    def _format_aliases(cls, v: Any):
        if isinstance(v, str):
            v = v.lower().removeprefix("image/")
            return IMAGE_SUFFIXES.get(v, v)
        return v

    @field_validator("background")
    @classmethod
    def _hex_colour(cls, v: str | None):
        """As '#rrggbb': one colour, one cache key, however it was written."""
        if v is None:
            return v
        r, g, b = parse_hex_colour(v)
        return "#" + "".join(f"{round(c * 255):02x}" for c in (r, g, b))

    @field_validator("datetime")
    @classmethod
    def _iso_datetime(cls, v: str):
        parse_datetime(v)
        return v

    def __init__(self, **data: Any):
        """As pydantic's, but bad values raise InputError naming each field."""
        try:
            super().__init__(**data)
        except ValidationError as e:
            raise _input_error(e) from None

    @classmethod
    def parse(cls, data: Any) -> ViewParams:
        """Validate a mapping (or pass a ViewParams through); InputError names each field."""
        if isinstance(data, cls):
            return data
        try:
            return cls.model_validate(data)
        except ValidationError as e:
            raise _input_error(e) from None


def _input_error(e: ValidationError) -> InputError:
    """NaN or infinity is "must be a finite number" (not a range rule that it cannot meet)."""
    return InputError([(".".join(str(p) for p in err["loc"]) or "params",
                        "must be a finite number" if err["type"] == "finite_number"
                        else err["msg"].removeprefix("Value error, ")) for err in e.errors()])


def poi_values(v: str | list | tuple) -> list[float]:
    """[x, y] or [x, y, z] of "x,y[,z]" or a sequence of numbers; ValueError otherwise."""
    parts = v.split(",") if isinstance(v, str) else list(v)
    try:
        values = [float(p) for p in parts]
    except (TypeError, ValueError):
        values = []
    if len(values) not in (2, 3):
        raise ValueError("must be x,y or x,y,z in metres")
    return values


def parse_hex_colour(text: str) -> tuple[float, float, float]:
    """'#rrggbb', 'rrggbb' or '0xrrggbb' (as java.awt.Color.decode reads it) -> linear 0..1 RGB."""
    s = text.strip().lower()
    for prefix in ("#", "0x"):
        s = s.removeprefix(prefix)
    if len(s) != 6 or any(ch not in "0123456789abcdef" for ch in s):
        raise ValueError(f"background must be a hex colour like #87ceeb, got {text!r}")
    return tuple(int(s[i:i + 2], 16) / 255.0 for i in (0, 2, 4))


def parse_datetime(text: str) -> datetime:
    try:
        return datetime.fromisoformat(text.strip())
    except ValueError:
        raise ValueError(f"datetime must be ISO 8601 like 2025-06-21T15:00:00+02:00, got {text!r}") from None


# --- the sun --------------------------------------------------------------------------------

def sun_position(when: str | datetime, lat: float, lon: float) -> tuple[float, float]:
    """(azimuth degrees clockwise from north, elevation degrees) of the sun.

    NOAA's low-precision solar equations (fractional year, equation of time, declination):
    within a few tenths of a degree, ample for lighting.
    """
    t = parse_datetime(when) if isinstance(when, str) else when
    if t.tzinfo is not None:
        utc = t.astimezone(UTC).replace(tzinfo=None)
    else:  # local mean solar time -> UTC
        utc = t - timedelta(hours=lon / 15.0)
    start = datetime(utc.year, 1, 1)
    days_in_year = 366 if (utc.year % 4 == 0 and (utc.year % 100 != 0 or utc.year % 400 == 0)) else 365
    hours = utc.hour + utc.minute / 60 + utc.second / 3600
    doy = (utc - start).days + 1
    g = 2 * math.pi / days_in_year * (doy - 1 + (hours - 12) / 24)
    eqtime = 229.18 * (0.000075 + 0.001868 * math.cos(g) - 0.032077 * math.sin(g)
                       - 0.014615 * math.cos(2 * g) - 0.040849 * math.sin(2 * g))
    decl = (0.006918 - 0.399912 * math.cos(g) + 0.070257 * math.sin(g) - 0.006758 * math.cos(2 * g)
            + 0.000907 * math.sin(2 * g) - 0.002697 * math.cos(3 * g) + 0.00148 * math.sin(3 * g))
    true_solar_min = hours * 60 + eqtime + 4 * lon
    hour_angle = math.radians(true_solar_min / 4 - 180)
    phi = math.radians(lat)
    cos_zen = math.sin(phi) * math.sin(decl) + math.cos(phi) * math.cos(decl) * math.cos(hour_angle)
    zen = math.acos(max(-1.0, min(1.0, cos_zen)))
    elevation = 90 - math.degrees(zen)
    # azimuth from north, clockwise
    az = math.atan2(math.sin(hour_angle),
                    math.cos(hour_angle) * math.sin(phi) - math.tan(decl) * math.cos(phi))
    azimuth = (math.degrees(az) + 180) % 360
    return azimuth, elevation


def sun_vector(azimuth: float, elevation: float) -> np.ndarray:
    """Unit vector towards the sun in the landscape frame (x east, y north, z up)."""
    a, e = math.radians(azimuth), math.radians(elevation)
    return np.array([math.sin(a) * math.cos(e), math.cos(a) * math.cos(e), math.sin(e)])


# --- the camera -----------------------------------------------------------------------------

@dataclass(frozen=True)
class Camera:
    """A resolved observer: where the eye is, where it looks, and its matrices (float64)."""
    eye: np.ndarray
    poi: np.ndarray
    forward: np.ndarray
    right: np.ndarray
    up: np.ndarray
    near: float
    far: float
    aov: float          # vertical, degrees
    width: int
    height: int

    @property
    def focal_px(self) -> float:
        """Pixels per unit of tangent: an object of size s at depth d spans s * focal_px / d px."""
        return self.height / (2 * math.tan(math.radians(self.aov) / 2))

    @property
    def view(self) -> np.ndarray:
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = self.right, self.up, -self.forward
        m[:3, 3] = -m[:3, :3] @ self.eye
        return m

    @property
    def projection(self) -> np.ndarray:
        f = 1 / math.tan(math.radians(self.aov) / 2)
        n, fa = self.near, self.far
        a = self.width / self.height
        return np.array([[f / a, 0, 0, 0], [0, f, 0, 0],
                         [0, 0, (fa + n) / (n - fa), 2 * fa * n / (n - fa)], [0, 0, -1, 0]])

    @property
    def view_projection(self) -> np.ndarray:
        return self.projection @ self.view

    def gl_matrix(self) -> bytes:
        """The view-projection as GLSL expects it (column-major float32)."""
        return self.view_projection.T.astype("f4").tobytes()

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pixel (column, row from the top) and depth of (n, 3) world points."""
        p = np.c_[points, np.ones(len(points))] @ self.view_projection.T
        w = p[:, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            px = (p[:, 0] / w * 0.5 + 0.5) * self.width
            py = (0.5 - p[:, 1] / w * 0.5) * self.height
        return px, py, w


def framing_distance(extent: float, pitch: float, aov: float) -> float:
    """The default distance: the landscape's near edge at the bottom of the image (sky and the
    far edge above), or, looking steeply down, the whole landscape in view."""
    p, half = math.radians(pitch), math.radians(aov) / 2
    whole = 0.55 * extent / math.tan(half)
    if p + half >= math.radians(89):
        return whole
    fill = math.cos(p) - math.sin(p) / math.tan(p + half)
    return min(0.5 * extent / fill, whole) if fill > 0.05 else whole


#: The least height of the observer above the terrain (m): a person's eye.
MIN_EYE_CLEARANCE = 2.0


def make_camera(params: ViewParams, poi: np.ndarray, extent: float, ground_at, terrain_at=None) -> Camera:
    """Resolve the observer. ``ground_at(x, y)``: the highest terrain near (x, y), for the near
    plane; ``terrain_at(x, y)``: the terrain under (x, y). An eye that would be under the
    terrain (a negative pitch, a POI in a valley behind a ridge) is raised to
    MIN_EYE_CLEARANCE above it and looks at the POI from there."""
    yaw, pitch, roll = (math.radians(params.yaw % 360), math.radians(params.pitch),
                        math.radians(params.roll % 360))
    distance = params.distance or framing_distance(extent, params.pitch, params.aov)
    forward = np.array([math.sin(yaw) * math.cos(pitch), math.cos(yaw) * math.cos(pitch), -math.sin(pitch)])
    right = np.array([math.cos(yaw), -math.sin(yaw), 0.0])   # horizontal, whatever the pitch
    up = np.cross(right, forward)
    if roll:
        c, s = math.cos(roll), math.sin(roll)
        right, up = c * right - s * up, s * right + c * up
    eye = poi - forward * distance
    if terrain_at is not None:
        floor = terrain_at(eye[0], eye[1]) + MIN_EYE_CLEARANCE
        if eye[2] < floor:
            eye = np.array([eye[0], eye[1], floor])
            forward = (poi - eye) / np.linalg.norm(poi - eye)
            up = np.cross(right, forward)
            up /= np.linalg.norm(up)
            if roll:
                c, s = math.cos(roll), math.sin(roll)
                right, up = c * right - s * up, s * right + c * up
            distance = float(np.linalg.norm(poi - eye))
    clearance = eye[2] - ground_at(eye[0], eye[1])
    near = float(np.clip(0.3 * clearance, 0.5, 0.25 * distance))
    far = max(distance + 2.5 * extent, 0.0) + 100_000.0   # the apron reaches the horizon
    return Camera(eye=eye, poi=poi, forward=forward, right=right, up=up, near=near, far=far,
                  aov=params.aov, width=params.width, height=params.height)
