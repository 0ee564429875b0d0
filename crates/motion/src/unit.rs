//! Length units of motion files (DESIGN §2): BVH and ASF carry none, so a
//! reader is told one or infers it from standing height.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The length unit a skeleton's numbers are written in.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Unit {
    /// Metres.
    M,
    /// Centimetres.
    Cm,
    /// Millimetres.
    Mm,
    /// Inches.
    In,
    /// CMU's ASF unit, `:units length 0.45`: 1/0.45 inch. The cgspeed BVH
    /// conversions of the CMU database keep it.
    Cmu,
    /// Any other scale, in metres per file unit (an ASF `:units length L`
    /// gives `0.0254 / L`).
    Scale(f64),
}

/// Standing heights (metres) a person plausibly has; used to infer units.
const PLAUSIBLE_HEIGHT_M: (f64, f64) = (0.9, 2.4);
/// The height inference aims at; the candidate closest (in ratio) wins.
const TYPICAL_HEIGHT_M: f64 = 1.7;

impl Unit {
    /// Metres per unit.
    pub fn metres(self) -> f64 {
        match self {
            Unit::M => 1.0,
            Unit::Cm => 0.01,
            Unit::Mm => 0.001,
            Unit::In => 0.0254,
            Unit::Cmu => 0.0254 / 0.45,
            Unit::Scale(s) => s,
        }
    }

    /// The unit of an ASF file's `:units length L` (file numbers are inches × L).
    pub fn from_asf_length(length: f64) -> Unit {
        if length == 0.45 {
            Unit::Cmu
        } else if length == 1.0 {
            Unit::In
        } else {
            Unit::Scale(0.0254 / length)
        }
    }

    /// Infers the unit from a skeleton's rest height in file units: the
    /// candidate that makes the figure closest to a typical person, among those
    /// giving a plausible standing height. `None` when none does (a toy chain).
    pub fn infer_from_height(height: f64) -> Option<Unit> {
        if !(height.is_finite() && height > 0.0) {
            return None;
        }
        [Unit::M, Unit::Cm, Unit::Mm, Unit::In, Unit::Cmu]
            .into_iter()
            .filter(|u| {
                let h = height * u.metres();
                (PLAUSIBLE_HEIGHT_M.0..=PLAUSIBLE_HEIGHT_M.1).contains(&h)
            })
            .min_by(|a, b| {
                let da = (height * a.metres() / TYPICAL_HEIGHT_M).ln().abs();
                let db = (height * b.metres() / TYPICAL_HEIGHT_M).ln().abs();
                da.total_cmp(&db)
            })
    }
}

impl fmt::Display for Unit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Unit::M => f.write_str("m"),
            Unit::Cm => f.write_str("cm"),
            Unit::Mm => f.write_str("mm"),
            Unit::In => f.write_str("in"),
            Unit::Cmu => f.write_str("cmu"),
            Unit::Scale(s) => write!(f, "{s}m"),
        }
    }
}

impl FromStr for Unit {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim() {
            "m" => Ok(Unit::M),
            "cm" => Ok(Unit::Cm),
            "mm" => Ok(Unit::Mm),
            "in" | "inch" => Ok(Unit::In),
            "cmu" => Ok(Unit::Cmu),
            other => match other.strip_suffix('m').map(str::parse::<f64>) {
                Some(Ok(v)) if v.is_finite() && v > 0.0 => Ok(Unit::Scale(v)),
                _ => Err(format!(
                    "unknown unit '{other}': expected m, cm, mm, in, cmu or a scale like 0.05m"
                )),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn infers_common_units_from_height() {
        assert_eq!(Unit::infer_from_height(1.75), Some(Unit::M));
        assert_eq!(Unit::infer_from_height(172.0), Some(Unit::Cm));
        assert_eq!(Unit::infer_from_height(1690.0), Some(Unit::Mm));
        assert_eq!(Unit::infer_from_height(68.0), Some(Unit::In));
        // A CMU subject is about 30 units of 1/0.45 inch.
        assert_eq!(Unit::infer_from_height(30.5), Some(Unit::Cmu));
        assert_eq!(Unit::infer_from_height(8.0), None);
        assert_eq!(Unit::infer_from_height(f64::NAN), None);
    }

    #[test]
    fn parses_and_prints() {
        for u in [
            Unit::M,
            Unit::Cm,
            Unit::Mm,
            Unit::In,
            Unit::Cmu,
            Unit::Scale(0.05),
        ] {
            assert_eq!(u.to_string().parse::<Unit>().unwrap(), u);
        }
        assert!("furlong".parse::<Unit>().is_err());
        assert!("-1m".parse::<Unit>().is_err());
    }
}
