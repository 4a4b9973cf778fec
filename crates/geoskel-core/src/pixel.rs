//! A pixel index's column and row without a division.
//!
//! The floods and searches over the image keep pixels as indices `y·w + x`; a
//! hardware division per pixel to get `(x, y)` back costs more than the rest of
//! their step. [`Columns`] divides by the image width with one multiplication
//! by a precomputed reciprocal and one correction.

/// Division by a fixed image width.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Columns {
    w: usize,
    /// `⌊2³² / w⌋`.
    m: u64,
}

impl Columns {
    /// For images `width` pixels wide (at least 1).
    pub fn new(width: usize) -> Self {
        let w = width.max(1);
        Columns {
            w,
            m: (1u64 << 32) / w as u64,
        }
    }

    /// `(p % w, p / w)`, exactly, for `p < 2³²`.
    #[inline(always)]
    pub fn xy(&self, p: usize) -> (usize, usize) {
        debug_assert!((p as u64) < 1 << 32);
        // p·m / 2³² undershoots p / w by less than p / 2³² < 1: the quotient or one
        // less.
        let mut y = ((p as u64 * self.m) >> 32) as usize;
        if (y + 1) * self.w <= p {
            y += 1;
        }
        (p - y * self.w, y)
    }
}

#[cfg(test)]
mod tests {
    use super::Columns;

    proptest::proptest! {
        /// The same column and row as `%` and `/`, for widths up to 2¹⁶ and every
        /// index below 2³² (and at the quotients' edges).
        #[test]
        fn matches_the_division(w in 1usize..65_536, p in 0u64..(1 << 32)) {
            let c = Columns::new(w);
            for q in [p as usize, (p as usize / w) * w, ((p as usize / w) * w).saturating_sub(1)] {
                proptest::prop_assert_eq!(c.xy(q), (q % w, q / w));
            }
        }
    }

    #[test]
    fn image_widths_over_their_pixels() {
        for w in [1usize, 3, 204, 320, 512, 640, 1280] {
            let c = Columns::new(w);
            for p in 0..w * 481 {
                assert_eq!(c.xy(p), (p % w, p / w), "w {w}, p {p}");
            }
        }
    }
}
