//! Floats as integers that sort the way `total_cmp` sorts them. A selection (a median, a
//! quantile, a trimmed range) over the keys picks the element the same selection over the floats
//! with `total_cmp` picks, on plain integer comparisons: the order-statistic loops of terrain
//! analysis and box fitting run a few times faster and give bit-identical values.
//!
//! ```
//! use embodied_nav_mcp::geometry::order::{f64_from_key, f64_key};
//! let mut keys: Vec<i64> = [0.5, -2.0, 3.0, -0.0].iter().map(|&x| f64_key(x)).collect();
//! keys.sort_unstable();
//! assert_eq!(f64_from_key(keys[0]), -2.0);
//! ```

/// A float type's key and its inverse: flipping the low bits of a negative value's bit pattern
/// (those below the sign) makes signed integer order `total_cmp`'s, and the flip is its own inverse.
macro_rules! total_order_key {
    ($float:ty, $bits:ty, $int:ty, $key:ident, $from_key:ident) => {
        #[doc = concat!("`x` as an integer whose order is `", stringify!($float), "::total_cmp`'s.")]
        #[inline]
        pub fn $key(x: $float) -> $int {
            let b = x.to_bits() as $int;
            b ^ (((b >> (<$int>::BITS - 1)) as $bits) >> 1) as $int
        }

        #[doc = concat!("The inverse of [`", stringify!($key), "`].")]
        #[inline]
        pub fn $from_key(k: $int) -> $float {
            <$float>::from_bits($key(<$float>::from_bits(k as $bits)) as $bits)
        }
    };
}

total_order_key!(f32, u32, i32, f32_key, f32_from_key);
total_order_key!(f64, u64, i64, f64_key, f64_from_key);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f32_keys_order_as_total_cmp_and_invert() {
        let zs = [
            -2.5f32,
            -0.0,
            0.0,
            1e-30,
            -1e-30,
            0.75,
            3.0,
            f32::MAX,
            f32::MIN,
            -1.5,
            f32::INFINITY,
            f32::NEG_INFINITY,
        ];
        for &a in &zs {
            assert_eq!(f32_from_key(f32_key(a)).to_bits(), a.to_bits());
            for &b in &zs {
                assert_eq!(f32_key(a).cmp(&f32_key(b)), a.total_cmp(&b), "{a} {b}");
            }
        }
    }

    #[test]
    fn f64_keys_order_as_total_cmp_and_invert() {
        let xs = [
            -2.5f64,
            -0.0,
            0.0,
            1e-300,
            -1e-300,
            0.75,
            3.0,
            f64::MAX,
            f64::MIN,
            -1.5,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
        ];
        for &a in &xs {
            assert_eq!(f64_from_key(f64_key(a)).to_bits(), a.to_bits());
            for &b in &xs {
                assert_eq!(f64_key(a).cmp(&f64_key(b)), a.total_cmp(&b), "{a} {b}");
            }
        }
    }
}
