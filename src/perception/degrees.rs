//! Angles the configuration file writes in degrees and the code holds in radians: the serde adapter
//! for such a field of a params type, `#[serde(rename = "fov_deg", with = "crate::perception::degrees")]`
//! on `fov_rad`. One field, one default (in radians, in the params' `Default`); only the file's
//! spelling is degrees, because people write angles in degrees.
//!
//! Written values are rounded to 1e-9 degree, so `serve --help` shows `1.5`, not the
//! `1.5000000000000002` that `1.5f64.to_radians().to_degrees()` gives; reading the rounded value
//! back yields the same radians for every default here.

use serde::{Deserialize, Deserializer, Serializer};

/// Radians out as degrees.
pub fn serialize<S: Serializer>(rad: &f64, s: S) -> Result<S::Ok, S::Error> {
    let deg = rad.to_degrees();
    s.serialize_f64((deg * 1e9).round() / 1e9)
}

/// Degrees in as radians.
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    f64::deserialize(d).map(f64::to_radians)
}

#[cfg(test)]
mod tests {
    #[derive(serde::Serialize, serde::Deserialize, PartialEq, Debug)]
    struct Angle {
        #[serde(rename = "half_angle_deg", with = "super")]
        half_angle_rad: f64,
    }

    #[test]
    fn degrees_in_the_file_radians_in_the_field() {
        let a: Angle = toml::from_str("half_angle_deg = -15.0\n").expect("parse");
        assert!((a.half_angle_rad - (-15f64).to_radians()).abs() < 1e-15);
        let text = toml::to_string(&Angle {
            half_angle_rad: 1.5f64.to_radians(),
        })
        .expect("write");
        assert_eq!(text.trim(), "half_angle_deg = 1.5");
        let back: Angle = toml::from_str(&text).expect("parse");
        assert_eq!(back.half_angle_rad, 1.5f64.to_radians());
    }
}
