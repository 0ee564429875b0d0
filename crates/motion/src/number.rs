//! Fast decimal parsing and shortest round-trip printing of f64, shared by the
//! text formats.
//!
//! Motion files are almost all short decimals ("-13.8102"). For those the
//! exact answer is one integer-to-float conversion and one multiplication or
//! division by an exactly representable power of ten (Clinger's fast path),
//! several times faster than a general parser; everything else (long
//! mantissas, exponents, `nan`) falls back to `fast-float2`, which is
//! correctly rounded too, so the result never depends on the path taken.

/// 10^0 … 10^22: every one is exact in f64.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// Parses all of `token` as a number. `None` when it is not one entirely.
#[inline]
pub(crate) fn parse_f64(token: &[u8]) -> Option<f64> {
    if let Some(v) = parse_simple_decimal(token) {
        return Some(v);
    }
    match fast_float2::parse_partial::<f64, _>(token) {
        Ok((v, used)) if used == token.len() => Some(v),
        _ => None,
    }
}

/// Parses the number that starts at `s[i]` and ends at the next byte ≤ `' '`
/// (or the end). Returns the value and the index after it; `None` when the
/// token there is not a number. One pass over the bytes for the common short
/// decimal, which is what makes frame data fast to read.
#[inline]
pub(crate) fn parse_f64_at(s: &[u8], i: usize) -> Option<(f64, usize)> {
    let mut j = i;
    let neg = s.get(j) == Some(&b'-');
    if neg || s.get(j) == Some(&b'+') {
        j += 1;
    }
    let digits_start = j;
    let mut mantissa: u64 = 0;
    while let Some(d) = s.get(j).map(|b| b.wrapping_sub(b'0')).filter(|d| *d <= 9) {
        mantissa = mantissa.wrapping_mul(10).wrapping_add(d as u64);
        j += 1;
    }
    let int_digits = j - digits_start;
    let mut frac_digits = 0;
    if s.get(j) == Some(&b'.') {
        j += 1;
        let frac_start = j;
        while let Some(d) = s.get(j).map(|b| b.wrapping_sub(b'0')).filter(|d| *d <= 9) {
            mantissa = mantissa.wrapping_mul(10).wrapping_add(d as u64);
            j += 1;
        }
        frac_digits = j - frac_start;
    }
    let ends = s.get(j).is_none_or(|&b| b <= b' ');
    let digits = int_digits + frac_digits;
    if ends && digits > 0 && digits <= 19 && frac_digits <= 22 && mantissa <= (1u64 << 53) {
        let v = mantissa as f64 / POW10[frac_digits];
        return Some((if neg { -v } else { v }, j));
    }
    // Anything else: find the token's end and take the general path.
    let end = s[i..]
        .iter()
        .position(|&b| b <= b' ')
        .map_or(s.len(), |k| i + k);
    parse_f64(&s[i..end]).map(|v| (v, end))
}

/// `[+-]digits[.digits]` with at most 19 significant digits and a
/// representable fast-path exponent; `None` otherwise (the caller falls back).
#[inline]
fn parse_simple_decimal(s: &[u8]) -> Option<f64> {
    let (neg, mut i) = match s.first()? {
        b'-' => (true, 1),
        b'+' => (false, 1),
        _ => (false, 0),
    };
    let mut mantissa: u64 = 0;
    let mut digits = 0u32;
    let int_start = i;
    while i < s.len() && s[i].is_ascii_digit() {
        mantissa = mantissa.wrapping_mul(10).wrapping_add((s[i] - b'0') as u64);
        i += 1;
    }
    digits += (i - int_start) as u32;
    let mut frac_digits = 0usize;
    if i < s.len() && s[i] == b'.' {
        i += 1;
        let frac_start = i;
        while i < s.len() && s[i].is_ascii_digit() {
            mantissa = mantissa.wrapping_mul(10).wrapping_add((s[i] - b'0') as u64);
            i += 1;
        }
        frac_digits = i - frac_start;
        digits += frac_digits as u32;
    }
    // Leading zeros do not count against the 19 digits u64 holds exactly, but
    // keeping the rule simple costs only a fallback on rare inputs.
    if digits == 0 || digits > 19 || i != s.len() || frac_digits > 22 {
        return None;
    }
    if mantissa > (1u64 << 53) {
        return None;
    }
    let v = mantissa as f64 / POW10[frac_digits];
    Some(if neg { -v } else { v })
}

/// Appends `v` so that it parses back to exactly the same f64 (sign of zero
/// included): integers without a fraction, the rest in the shortest form.
#[inline]
pub(crate) fn push_f64(out: &mut Vec<u8>, v: f64) {
    if v == v.trunc() && v.abs() < 1e15 {
        if v == 0.0 && v.is_sign_negative() {
            out.extend_from_slice(b"-0");
        } else {
            push_i64(out, v as i64);
        }
        return;
    }
    let mut buf = ryu::Buffer::new();
    out.extend_from_slice(buf.format(v).as_bytes());
}

fn push_i64(out: &mut Vec<u8>, v: i64) {
    if v < 0 {
        out.push(b'-');
    }
    let mut u = v.unsigned_abs();
    let mut buf = [0u8; 20];
    let mut i = buf.len();
    loop {
        i -= 1;
        buf[i] = b'0' + (u % 10) as u8;
        u /= 10;
        if u == 0 {
            break;
        }
    }
    out.extend_from_slice(&buf[i..]);
}

/// `v` as text that parses back to the same value.
pub fn format_f64(v: f64) -> String {
    let mut out = Vec::new();
    push_f64(&mut out, v);
    String::from_utf8(out).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn parses_like_std() {
        for s in [
            "0",
            "-0",
            "1",
            "-3.0",
            "0.016666666666666666",
            ".0083333",
            "-9.23872e-007",
            "1.23456789012345678901",
            "+2.5",
            "1e300",
            "-0.00000",
            "123456789012345678",
            "9007199254740993",
            "0.1",
            "3.",
            "nan",
            "inf",
        ] {
            let got = parse_f64(s.as_bytes()).unwrap();
            let want: f64 = s.parse().unwrap();
            assert!(
                got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                "{s}: {got} vs {want}"
            );
        }
        for s in ["", "-", ".", "1.2.3", "abc", "1-", "1e", "--1", "0x10"] {
            assert_eq!(parse_f64(s.as_bytes()), None, "{s}");
        }
    }

    proptest! {
        #[test]
        fn printing_round_trips(v in any::<f64>().prop_filter("finite", |v| v.is_finite())) {
            let s = format_f64(v);
            prop_assert_eq!(parse_f64(s.as_bytes()).unwrap().to_bits(), v.to_bits());
        }

        #[test]
        fn fast_path_is_correctly_rounded(int in 0u64..10_000_000, frac in 0u64..100_000_000, neg: bool) {
            let s = format!("{}{int}.{frac:08}", if neg { "-" } else { "" });
            let want: f64 = s.parse().unwrap();
            prop_assert_eq!(parse_f64(s.as_bytes()).unwrap().to_bits(), want.to_bits());
        }
    }
}
