"""A RealSense D455 depth model in numpy: intrinsics from the datasheet and stereo depth noise.

The simulated camera renders ideal depth; `apply_depth_noise` turns it into what the D455's
stereo pipeline would report, working in disparity as the camera does (left imager is the
reference, the right imager sits `baseline_m` along the camera's +X):

- Gaussian disparity noise whose total RMS (with quantisation) is `subpixel_rms_px`, which gives
  Intel's RMS depth error RMS(z) = z^2 * subpixel_rms / (f_px * B)  (~1.9 mm at 1 m, 848 px);
- disparity quantised to `subpixel_step_px` (the D4 ASIC's 1/8 px subpixel step);
- zeros where the right imager cannot see the point: the invalid band on the left edge (u < d,
  about f*B/z columns wide) and occlusion shadows left of foreground edges;
- dropout at depth discontinuities, zeros nearer than the disparity search range allows
  (min range f*B/126 px = 0.34 m at 848x480) and beyond `max_range_m`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from racer_real.contracts import CameraIntrinsics
from racer_real.errors import ConfigError

_ALIGN_TO = ("depth", "color")


@dataclasses.dataclass(frozen=True, kw_only=True)
class D455Config:
    """The D455's imagers and stereo pipeline (Intel datasheet values by default)."""

    depth_width_px: int = 848  # the D455's best depth mode
    depth_height_px: int = 480
    depth_hfov_deg: float = 87.0
    depth_vfov_deg: float = 58.0
    color_width_px: int = 1280  # global-shutter RGB imager
    color_height_px: int = 800
    color_hfov_deg: float = 90.0
    color_vfov_deg: float = 65.0
    # "depth": colour is registered to the depth image (rs.align to depth), so the observation has
    # the depth imager's intrinsics; "color": depth is registered to the colour image instead.
    align_to: str = "depth"
    baseline_m: float = 0.095
    disparity_search_px: float = 126.0  # D4 disparity search range: sets the min range f*B/126
    max_range_m: float = 6.0  # beyond this the D455's error (>2% of z) makes depth useless here
    subpixel_rms_px: float = 0.08  # Intel's RMS subpixel error, quantisation included
    subpixel_step_px: float = 0.125  # disparity quantisation step
    depth_unit_m: float = 0.001  # z16 output unit; noisy depth is rounded to it
    edge_threshold_px: float = 1.5  # a disparity jump this large between neighbours is an edge
    edge_dropout_px: int = 1  # pixels zeroed on each side of an edge (the matcher's window straddles it)
    occlusion: bool = True  # zero what the right imager cannot see behind foreground edges
    invalid_left_band: bool = True  # zero the left columns the right imager does not see (u < d)
    noise: bool = True  # False: ideal depth, only inf/NaN/negative -> 0

    def __post_init__(self):
        if self.align_to not in _ALIGN_TO:
            raise ConfigError(f"D455Config.align_to must be one of {_ALIGN_TO}, got {self.align_to!r}")
        for name in ("depth_width_px", "depth_height_px", "color_width_px", "color_height_px"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"D455Config.{name} must be positive, got {getattr(self, name)}")
        for name in ("depth_hfov_deg", "depth_vfov_deg", "color_hfov_deg", "color_vfov_deg"):
            if not 0.0 < getattr(self, name) < 180.0:
                raise ConfigError(f"D455Config.{name} must lie in (0, 180) degrees, got {getattr(self, name)}")
        for name in ("baseline_m", "disparity_search_px", "subpixel_step_px", "depth_unit_m", "edge_threshold_px"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"D455Config.{name} must be positive, got {getattr(self, name)}")
        if self.subpixel_rms_px < 0 or self.edge_dropout_px < 0:
            raise ConfigError("D455Config.subpixel_rms_px and edge_dropout_px must be >= 0, got "
                              f"{self.subpixel_rms_px} and {self.edge_dropout_px}")
        if self.subpixel_rms_px ** 2 < self.subpixel_step_px ** 2 / 12:
            raise ConfigError(f"D455Config.subpixel_rms_px {self.subpixel_rms_px} is below the RMS of the "
                              f"quantisation alone ({self.subpixel_step_px / math.sqrt(12):.4f} px): "
                              "raise it or make subpixel_step_px smaller")
        if self.max_range_m <= self.min_range_m:
            raise ConfigError(f"D455Config.max_range_m {self.max_range_m} must exceed the min range "
                              f"{self.min_range_m:.3f} m (f*B/disparity_search_px)")

    @property
    def stereo_focal_px(self) -> float:
        """Focal length of the depth imagers, in depth pixels (Intel's f_px = width/2 / tan(HFOV/2))."""
        return 0.5 * self.depth_width_px / math.tan(math.radians(self.depth_hfov_deg) / 2)

    @property
    def min_range_m(self) -> float:
        """Nearest depth the disparity search reaches: 0.337 m at 848x480."""
        return self.stereo_focal_px * self.baseline_m / self.disparity_search_px

    def depth_rms_m(self, z_m: float | np.ndarray) -> float | np.ndarray:
        """Intel's RMS depth error at distance z."""
        return np.square(z_m) * self.subpixel_rms_px / (self.stereo_focal_px * self.baseline_m)

    def intrinsics(self) -> CameraIntrinsics:
        """Intrinsics of the registered RGB-D image (the depth imager's unless `align_to` is "color")."""
        if self.align_to == "depth":
            w, h, hfov, vfov = self.depth_width_px, self.depth_height_px, self.depth_hfov_deg, self.depth_vfov_deg
        else:
            w, h, hfov, vfov = self.color_width_px, self.color_height_px, self.color_hfov_deg, self.color_vfov_deg
        return CameraIntrinsics.from_fov(w, h, hfov, vfov, depth_scale_m=self.depth_unit_m)

    def apply_depth_noise(self, depth_m: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Ideal depth (H, W) in metres (+inf or 0 where nothing is seen) -> what the D455 reports:
        float32 metres, 0 = invalid. The input is never modified."""
        intr = self.intrinsics()
        depth = np.asarray(depth_m, dtype=np.float32)
        if depth.shape != (intr.height_px, intr.width_px):
            raise ValueError(f"depth must be ({intr.height_px}, {intr.width_px}) for this D455Config, "
                             f"got {depth.shape}")
        seen = np.isfinite(depth) & (depth > 0)
        if not self.noise:
            return np.where(seen, depth, np.float32(0.0)).astype(np.float32)

        z = np.where(seen, depth, np.float32(1.0)).astype(np.float64)
        fb = self.stereo_focal_px * self.baseline_m
        disparity = np.where(seen, fb / z, 0.0)  # (H, W) in depth-imager pixels
        # Geometry (band, occlusion, edges) lives on the registered image's pixel grid.
        disparity_img = disparity * (intr.fx / self.stereo_focal_px)
        valid = seen & (disparity <= self.disparity_search_px) & (depth <= self.max_range_m)
        if self.invalid_left_band or self.occlusion:
            valid &= ~_unseen_by_right_imager(disparity_img, seen, self.invalid_left_band, self.occlusion)
        if self.edge_dropout_px > 0:
            valid &= ~_near_edges(disparity_img, self.edge_threshold_px, self.edge_dropout_px)

        # Gaussian part of the subpixel error: quantisation supplies the rest of the total RMS.
        sigma_px = math.sqrt(self.subpixel_rms_px ** 2 - self.subpixel_step_px ** 2 / 12)
        noisy = disparity + rng.normal(0.0, sigma_px, size=disparity.shape)
        noisy = np.round(noisy / self.subpixel_step_px) * self.subpixel_step_px
        valid &= noisy > 0
        z_out = fb / np.where(valid, noisy, 1.0)
        z_out = np.round(z_out / self.depth_unit_m) * self.depth_unit_m
        return np.where(valid, z_out, 0.0).astype(np.float32)


def _unseen_by_right_imager(disparity_px: np.ndarray, seen: np.ndarray, left_band: bool,
                            occlusion: bool) -> np.ndarray:
    """Pixels of the left (reference) image that the right imager cannot match.

    A left pixel at column u with disparity d lands at u - d in the right image: off the image when
    u - d < 0 (the left band, f*B/z wide), hidden when a pixel further right lands at or left of
    it (a nearer surface covers it: the shadow left of a foreground edge).
    """
    h, w = disparity_px.shape
    u = np.arange(w, dtype=np.float64)[None, :]  # (1, W)
    # Rectified stereo shares the principal point, so the right-image column is u - d.
    u_right = np.where(seen, u - disparity_px, np.inf)  # (H, W); empty pixels cover nothing
    unseen = np.zeros((h, w), dtype=bool)
    if left_band:
        unseen |= seen & (u_right < 0)
    if occlusion:
        # Minimum of u_right over all columns strictly to the right, per row.
        right_min = np.minimum.accumulate(u_right[:, ::-1], axis=1)[:, ::-1]  # (H, W) min over u' >= u
        right_min = np.concatenate([right_min[:, 1:], np.full((h, 1), np.inf)], axis=1)  # u' > u
        unseen |= seen & (right_min <= u_right)
    return unseen


def _near_edges(disparity_px: np.ndarray, threshold_px: float, width_px: int) -> np.ndarray:
    """Pixels within `width_px` of a disparity jump above `threshold_px` (horizontal or vertical)."""
    h, w = disparity_px.shape
    edge = np.zeros((h, w), dtype=bool)
    jump_x = np.abs(np.diff(disparity_px, axis=1)) > threshold_px  # (H, W-1) between u and u+1
    edge[:, :-1] |= jump_x
    edge[:, 1:] |= jump_x
    jump_y = np.abs(np.diff(disparity_px, axis=0)) > threshold_px  # (H-1, W) between v and v+1
    edge[:-1, :] |= jump_y
    edge[1:, :] |= jump_y
    grown = edge.copy()
    for k in range(1, width_px):  # dilate by a (2k+1) cross, cheap for the 1-3 px widths used
        grown[:, k:] |= edge[:, :-k]
        grown[:, :-k] |= edge[:, k:]
        grown[k:, :] |= edge[:-k, :]
        grown[:-k, :] |= edge[k:, :]
    return grown
