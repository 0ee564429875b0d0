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
    if let Some((v, end)) = short_decimal_at(token, 0) {
        if end == token.len() {
            return Some(v);
        }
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
    if let Some(done) = short_decimal_at(s, i) {
        return Some(done);
    }
    // Anything else: find the token's end and take the general path.
    let end = s[i..]
        .iter()
        .position(|&b| b <= b' ')
        .map_or(s.len(), |k| i + k);
    parse_f64(&s[i..end]).map(|v| (v, end))
}

/// Clinger's fast path for `[+-]digits[.digits]` ending at a byte ≤ `' '`
/// (or the end), with at most 19 significant digits: `None` for anything
/// else, which the caller hands to the general parser.
#[inline(always)]
pub(crate) fn short_decimal_at(s: &[u8], i: usize) -> Option<(f64, usize)> {
    // Signs in motion data are random: step over one without a branch, which
    // would mispredict half the time and cost more than the rest of the parse.
    let first = s.get(i).copied().unwrap_or(0);
    let neg = first == b'-';
    let mut j = i + usize::from(neg | (first == b'+'));
    let (mut mantissa, int_digits) = digit_run(s, j);
    j += int_digits;
    let mut frac_digits = 0;
    if s.get(j) == Some(&b'.') {
        j += 1;
        let (frac, n) = digit_run(s, j);
        j += n;
        frac_digits = n;
        // Past 19 digits this wraps, and the count rejects it below.
        mantissa = mantissa
            .wrapping_mul(POW10_U64[n.min(19)])
            .wrapping_add(frac);
    }
    let ends = s.get(j).is_none_or(|&b| b <= b' ');
    let digits = int_digits + frac_digits;
    if ends && digits > 0 && digits <= 19 && frac_digits <= 22 && mantissa <= (1u64 << 53) {
        let v = mantissa as f64 / POW10[frac_digits];
        // The sign by bit: a branch here would mispredict on random signs.
        return Some((f64::from_bits(v.to_bits() | (u64::from(neg) << 63)), j));
    }
    None
}

/// 10^0 … 10^19 as integers.
const POW10_U64: [u64; 20] = {
    let mut t = [1u64; 20];
    let mut k = 1;
    while k < 20 {
        t[k] = t[k - 1] * 10;
        k += 1;
    }
    t
};

/// The run of ASCII digits at `s[j..]`: its value (wrapping past 19 digits,
/// which callers reject by the count) and its length.
///
/// Eight bytes at a time where the slice allows (SWAR): classify the bytes,
/// find the first non-digit, and convert the digits before it with three
/// multiplications instead of a branch per digit. Frame values are short
/// decimals ("-13.8102"), so one word almost always holds a whole run.
#[inline(always)]
fn digit_run(s: &[u8], mut j: usize) -> (u64, usize) {
    const ONES: u64 = 0x0101_0101_0101_0101;
    const HIGH: u64 = 0x8080_8080_8080_8080;
    let start = j;
    let mut value: u64 = 0;
    while let Some(word) = s.get(j..j + 8) {
        let chunk = u64::from_le_bytes([
            word[0], word[1], word[2], word[3], word[4], word[5], word[6], word[7],
        ]);
        // Per byte, with no carries between bytes (each lane ≤ 0x7f + 0x50):
        // a digit has its high bit clear, is ≥ '0' and < ':'.
        let low7 = chunk & !HIGH;
        let ge_0 = low7.wrapping_add(ONES * (0x80 - b'0' as u64));
        let ge_colon = low7.wrapping_add(ONES * (0x80 - b':' as u64));
        let digit = !chunk & ge_0 & !ge_colon & HIGH;
        let n = ((!digit & HIGH).trailing_zeros() / 8) as usize;
        if n > 0 {
            let digits = chunk.wrapping_sub(ONES * b'0' as u64) & (u64::MAX >> (64 - 8 * n));
            // Shift the digits to the high lanes: zero lanes in front are
            // leading zeros, and all eight lanes convert at once.
            let mut v = digits << (8 * (8 - n));
            v = (v.wrapping_mul(10) + (v >> 8)) & 0x00ff_00ff_00ff_00ff;
            v = (v.wrapping_mul(100) + (v >> 16)) & 0x0000_ffff_0000_ffff;
            v = v.wrapping_mul(10000) + (v >> 32);
            value = value
                .wrapping_mul(POW10_U64[n])
                .wrapping_add(v & 0xffff_ffff);
        }
        j += n;
        if n < 8 {
            return (value, j - start);
        }
    }
    while let Some(d) = s.get(j).map(|b| b.wrapping_sub(b'0')).filter(|d| *d <= 9) {
        value = value.wrapping_mul(10).wrapping_add(d as u64);
        j += 1;
    }
    (value, j - start)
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
        fn one_pass_parser_agrees_with_std(
            int in proptest::option::of(0u64..100_000_000_000),
            frac in proptest::option::of("[0-9]{0,24}"),
            neg: bool,
            tail in "([ \t\r\n][0-9]{0,9})?",
        ) {
            let mut s = String::new();
            if neg { s.push('-'); }
            if let Some(i) = int { s.push_str(&i.to_string()); }
            if let Some(f) = &frac { s.push('.'); s.push_str(f); }
            let text = format!("{s}{tail}");
            let got = parse_f64_at(text.as_bytes(), 0);
            match s.parse::<f64>() {
                Ok(want) if s != "." && s != "-." && s != "-" => {
                    let (v, end) = got.unwrap();
                    prop_assert_eq!(v.to_bits(), want.to_bits(), "{}", text);
                    prop_assert_eq!(end, s.len());
                }
                _ => prop_assert!(got.is_none() || s.is_empty(), "{}", text),
            }
        }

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
