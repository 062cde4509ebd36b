//! Numbers printed without core's float formatting, whose code and tables would be a large part
//! of the image: a decimal with three digits after the point, written with integer formatting
//! only. On the board defmt formats floats on the host, so [`Fixed`] passes the value through.

/// An `f32` printed as a fixed-point decimal (`-12.345`), `NaN`, `inf`, or beyond `1e12` as
/// `>1e12` (with its sign).
pub struct Fixed(pub f32);

#[cfg(feature = "qemu")]
impl core::fmt::Display for Fixed {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        /// Digits after the point: thousandths.
        const SCALE: f32 = 1000.0;
        /// Largest magnitude printed in full (the thousandths of larger values exceed an
        /// `f32`'s precision anyway).
        const LARGEST: f32 = 1e12;
        let v = self.0;
        if v.is_nan() {
            return f.write_str("NaN");
        }
        let sign = if v.is_sign_negative() && v != 0.0 {
            "-"
        } else {
            ""
        };
        let a = if v < 0.0 { -v } else { v };
        if a == f32::INFINITY {
            return write!(f, "{}inf", sign);
        }
        if a > LARGEST {
            return write!(f, "{}>1e12", sign);
        }
        // Rounded to the nearest thousandth; `as` truncates the non-negative value.
        let milli = (a * SCALE + 0.5) as u64;
        write!(f, "{}{}.{:03}", sign, milli / 1000, milli % 1000)
    }
}

#[cfg(feature = "hardware")]
impl defmt::Format for Fixed {
    fn format(&self, f: defmt::Formatter<'_>) {
        defmt::write!(f, "{}", self.0)
    }
}
