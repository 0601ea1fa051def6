//! Camera models: the challenge's equirectangular projection and gnomonic (pinhole) faces cut from it,
//! and the bearing (a ray from a camera by azimuth and elevation) that lifting works in.
//!
//! Directions are in the sensor-aligned camera frame: x forward, y left, z up, origin at the camera
//! (0.235 m above the lidar on the challenge robot). The equirectangular projection is exactly the
//! system's (`semanticScanGeneration.cpp`):
//!
//! `u = -W/(2 pi) * atan2(y, x) + W/2 + 1`, `v = -W/(2 pi) * atan(z / sqrt(x^2 + y^2)) + H/2 + 1`,
//!
//! and the pixel holding a direction is `(floor(u) mod W, floor(v))`. Both axes use `W/(2 pi)` pixels
//! per radian, so a 1920x640 image spans +-60 degrees of elevation.

use super::vec::{Vec3, wrap_angle};

/// Height of the camera above the lidar on the challenge robot (`cameraOffsetZ`).
pub const CAMERA_OFFSET_Z_M: f64 = 0.235;

/// The challenge's 360 camera model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Equirect {
    pub width: u32,
    pub height: u32,
}

impl Equirect {
    /// The challenge camera: 1920x640.
    pub const CHALLENGE: Equirect = Equirect {
        width: 1920,
        height: 640,
    };

    pub fn pixels_per_rad(&self) -> f64 {
        self.width as f64 / std::f64::consts::TAU
    }
    /// Continuous (u, v) of a direction, the system's formula (1-based offset included).
    pub fn project(&self, d: Vec3) -> (f64, f64) {
        let s = self.pixels_per_rad();
        let r = d.x.hypot(d.y);
        let u = -s * d.y.atan2(d.x) + self.width as f64 / 2.0 + 1.0;
        let v = -s * (d.z / r).atan() + self.height as f64 / 2.0 + 1.0;
        (u, v)
    }
    /// The pixel (column, row) that holds a direction, or `None` outside the vertical field of view.
    pub fn pixel(&self, d: Vec3) -> Option<(u32, u32)> {
        let (u, v) = self.project(d);
        if !(v >= 0.0 && v < self.height as f64) {
            return None;
        }
        let col = (u.floor() as i64).rem_euclid(self.width as i64) as u32;
        Some((col, v.floor() as u32))
    }
    /// Azimuth (rad, +left) of a continuous column coordinate `u`.
    pub fn azimuth_of_u(&self, u: f64) -> f64 {
        -(u - self.width as f64 / 2.0 - 1.0) / self.pixels_per_rad()
    }
    /// Elevation (rad, +up) of a continuous row coordinate `v`.
    pub fn elevation_of_v(&self, v: f64) -> f64 {
        -(v - self.height as f64 / 2.0 - 1.0) / self.pixels_per_rad()
    }
    /// Azimuth and elevation of a pixel's centre.
    pub fn pixel_bearing(&self, col: u32, row: u32) -> (f64, f64) {
        (
            self.azimuth_of_u(col as f64 + 0.5),
            self.elevation_of_v(row as f64 + 0.5),
        )
    }
    /// Unit direction through a continuous image point.
    pub fn direction_of(&self, u: f64, v: f64) -> Vec3 {
        direction(self.azimuth_of_u(u), self.elevation_of_v(v))
    }
}

/// Unit direction from azimuth (about +z from +x) and elevation.
pub fn direction(azimuth_rad: f64, elevation_rad: f64) -> Vec3 {
    let (se, ce) = elevation_rad.sin_cos();
    let (sa, ca) = azimuth_rad.sin_cos();
    Vec3::new(ce * ca, ce * sa, se)
}

/// A bearing in the map frame: a ray from `origin` (a camera) along azimuth and elevation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bearing {
    pub origin: Vec3,
    pub azimuth_rad: f64,
    pub elevation_rad: f64,
}

impl Bearing {
    pub fn direction(&self) -> Vec3 {
        direction(self.azimuth_rad, self.elevation_rad)
    }
}

/// A square pinhole face looking along azimuth `yaw_rad` (level, no pitch), cut from the panorama.
/// Image x grows to the right, y downward; the principal point is the image centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gnomonic {
    /// Azimuth of the optical axis in the camera frame (rad, +left).
    pub yaw_rad: f64,
    /// Horizontal (= vertical) field of view, rad.
    pub fov_rad: f64,
    /// Side length in pixels.
    pub size: u32,
}

impl Gnomonic {
    /// Focal length in pixels.
    pub fn focal_px(&self) -> f64 {
        self.size as f64 / 2.0 / (self.fov_rad / 2.0).tan()
    }
    /// Camera-frame direction (not normalised) through the continuous image point (x, y).
    pub fn direction_of(&self, x: f64, y: f64) -> Vec3 {
        let f = self.focal_px();
        let c = self.size as f64 / 2.0;
        let (right, down) = ((x - c) / f, (y - c) / f);
        let (s, co) = self.yaw_rad.sin_cos();
        // forward = (cos, sin, 0); right = (sin, -cos, 0); up = (0, 0, 1)
        Vec3::new(co + right * s, s - right * co, -down)
    }
    /// Continuous image point of a direction, or `None` when it points away from the face.
    pub fn project(&self, d: Vec3) -> Option<(f64, f64)> {
        let (s, co) = self.yaw_rad.sin_cos();
        let fwd = d.x * co + d.y * s;
        if fwd <= 1e-9 {
            return None;
        }
        let right = d.x * s - d.y * co;
        let f = self.focal_px();
        let c = self.size as f64 / 2.0;
        Some((c + f * right / fwd, c - f * d.z / fwd))
    }
    /// Faces that cover the horizon: `count` faces at equal spacing starting forward.
    pub fn ring(count: u32, fov_rad: f64, size: u32) -> Vec<Gnomonic> {
        (0..count)
            .map(|k| Gnomonic {
                yaw_rad: wrap_angle(k as f64 * std::f64::consts::TAU / count as f64),
                fov_rad,
                size,
            })
            .collect()
    }
}

/// The sampling of one gnomonic face from an equirectangular image of one size, precomputed: for
/// every face pixel, the four panorama pixels around the point its ray projects to and the bilinear
/// weights (8-bit fixed point). Building it costs the trigonometry; applying it is integer
/// arithmetic, so a caller that cuts the same faces from every frame builds it once.
#[derive(Debug, Clone, PartialEq)]
pub struct ResampleMap {
    size: usize,
    /// Byte offsets of the (top-left, top-right, bottom-left, bottom-right) neighbours.
    taps: Vec<[u32; 4]>,
    /// Weights of the right column and the bottom row, 0..=256.
    weights: Vec<(u16, u16)>,
}

impl ResampleMap {
    pub fn new(pano: &Equirect, face: &Gnomonic) -> Self {
        let n = face.size as usize;
        let (w, h) = (pano.width as i64, pano.height as i64);
        let mut taps = Vec::with_capacity(n * n);
        let mut weights = Vec::with_capacity(n * n);
        let off =
            |c: i64, r: i64| -> u32 { ((r.clamp(0, h - 1) * w + c.rem_euclid(w)) * 3) as u32 };
        for y in 0..n {
            for x in 0..n {
                let d = face.direction_of(x as f64 + 0.5, y as f64 + 0.5);
                let (u, v) = pano.project(d);
                // Pixel centres sit at integer + 0.5 in (u, v).
                let (fu, fv) = (u - 0.5, v - 0.5);
                let (u0, v0) = (fu.floor(), fv.floor());
                let (au, av) = (
                    ((fu - u0) * 256.0).round() as u16,
                    ((fv - v0) * 256.0).round() as u16,
                );
                let (c, r) = (u0 as i64, v0 as i64);
                taps.push([off(c, r), off(c + 1, r), off(c, r + 1), off(c + 1, r + 1)]);
                weights.push((au, av));
            }
        }
        Self {
            size: n,
            taps,
            weights,
        }
    }

    /// The face's RGB pixels from `rgb` (row-major RGB8 of the panorama this map was built for).
    pub fn apply(&self, rgb: &[u8]) -> Vec<u8> {
        let mut out = vec![0u8; self.size * self.size * 3];
        // One bounds check a tap, not one a channel; a byte past the end reads as 0.
        let pixel = |offset: u32| -> [u32; 3] {
            let o = offset as usize;
            match rgb.get(o..o + 3) {
                Some(p) => [p[0].into(), p[1].into(), p[2].into()],
                None => std::array::from_fn(|ch| rgb.get(o + ch).copied().unwrap_or(0).into()),
            }
        };
        for ((t, &(au, av)), px) in self
            .taps
            .iter()
            .zip(&self.weights)
            .zip(out.chunks_exact_mut(3))
        {
            let (au, av) = (u32::from(au), u32::from(av));
            let (p0, p1, p2, p3) = (pixel(t[0]), pixel(t[1]), pixel(t[2]), pixel(t[3]));
            for ch in 0..3 {
                let top = p0[ch] * (256 - au) + p1[ch] * au;
                let bot = p2[ch] * (256 - au) + p3[ch] * au;
                px[ch] = ((top * (256 - av) + bot * av + (1 << 15)) >> 16) as u8;
            }
        }
        out
    }
}

/// Resample a gnomonic face from an RGB equirectangular image (bilinear, wrapping in azimuth,
/// clamping rows). `rgb` is row-major, 3 bytes a pixel, `pano.width * pano.height` pixels.
pub fn resample_face(pano: &Equirect, rgb: &[u8], face: &Gnomonic) -> Vec<u8> {
    ResampleMap::new(pano, face).apply(rgb)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equirect_pixel_bearing_pixel_round_trip() {
        let cam = Equirect::CHALLENGE;
        for &(col, row) in &[
            (0, 0),
            (959, 319),
            (960, 320),
            (1919, 639),
            (123, 456),
            (1500, 12),
        ] {
            let (az, el) = cam.pixel_bearing(col, row);
            assert_eq!(
                cam.pixel(direction(az, el)),
                Some((col, row)),
                "pixel {col},{row}"
            );
        }
    }

    #[test]
    fn forward_is_the_centre_column_and_left_is_the_left_half() {
        let cam = Equirect::CHALLENGE;
        let (u, v) = cam.project(Vec3::new(1.0, 0.0, 0.0));
        assert_eq!((u, v), (961.0, 321.0));
        let (u, _) = cam.project(Vec3::new(0.0, 1.0, 0.0));
        assert!((u - 481.0).abs() < 1e-9);
        // 60 degrees up is the top edge.
        let (_, v) = cam.project(direction(0.0, 60f64.to_radians()));
        assert!((v - 1.0).abs() < 1e-9);
    }

    #[test]
    fn gnomonic_round_trip_and_axis() {
        let f = Gnomonic {
            yaw_rad: 1.2,
            fov_rad: 100f64.to_radians(),
            size: 640,
        };
        let d = f.direction_of(320.0, 320.0).normalized();
        assert!((d.y.atan2(d.x) - 1.2).abs() < 1e-12 && d.z.abs() < 1e-12);
        let (x, y) = f.project(f.direction_of(100.25, 500.5)).unwrap_or_default();
        assert!((x - 100.25).abs() < 1e-9 && (y - 500.5).abs() < 1e-9);
        // Up in the world is up (smaller y) in the image.
        let (_, y_up) = f
            .project(Vec3::new(1.2f64.cos(), 1.2f64.sin(), 0.3))
            .unwrap_or_default();
        assert!(y_up < 320.0);
    }
}
