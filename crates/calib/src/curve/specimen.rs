//! Which specimen a curve was measured on, where the file says so: a JSON curve's
//! `specimen`, or a preamble line of a lab file such as `Specimen type: DC(T)`,
//! `Geometry;SE(B)` or `Standard: ASTM D7313`. A joint fit checks it against the curve's
//! scene, so a beam's curve is not fitted as a disk's.

use serde::{Deserialize, Serialize};

/// A specimen type, as scenes name them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpecimenKind {
    /// Disk-shaped compact tension, ASTM D7313.
    Dct,
    /// Single-edge notched beam in three-point bending.
    Seb,
}

impl SpecimenKind {
    /// The scene's name of it (`dct`, `seb`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Dct => "dct",
            Self::Seb => "seb",
        }
    }

    /// A stated type: `dct`, `DC(T)`, `disk-shaped compact tension`, `ASTM D7313`, `seb`,
    /// `SE(B)`, `three-point bending`, `3PB` (any case).
    pub fn parse(text: &str) -> Option<Self> {
        let t: String = text
            .to_lowercase()
            .chars()
            .filter(|c| !c.is_whitespace() && !"()-_".contains(*c))
            .collect();
        const DCT: [&str; 4] = ["dct", "diskshapedcompacttension", "astmd7313", "d7313"];
        const SEB: [&str; 5] = [
            "seb",
            "senb",
            "threepointbending",
            "3pb",
            "singleedgenotchedbeam",
        ];
        if DCT.contains(&t.as_str()) {
            Some(Self::Dct)
        } else if SEB.contains(&t.as_str()) {
            Some(Self::Seb)
        } else {
            None
        }
    }

    /// The type a preamble line states, if it is one (`Specimen type: DC(T)`); a line
    /// `Specimen: 12-3A` (an id) states none.
    pub fn of_preamble(line: &str) -> Option<Self> {
        let (key, value) = line.split_once([':', ';', '=', '\t', ','])?;
        let key = key.trim().to_lowercase();
        const KEYS: [&str; 6] = [
            "specimen",
            "specimen type",
            "geometry",
            "test",
            "test type",
            "standard",
        ];
        if !KEYS.contains(&key.as_str()) {
            return None;
        }
        let value = value.trim().trim_matches(['"', ';', ',']).trim();
        Self::parse(value)
    }
}

#[cfg(test)]
mod tests {
    use super::SpecimenKind;

    #[test]
    fn lab_files_state_the_specimen_in_their_own_words() {
        for (line, kind) in [
            ("Specimen type: DC(T)", Some(SpecimenKind::Dct)),
            ("Standard;ASTM D7313", Some(SpecimenKind::Dct)),
            ("geometry\tSE(B)", Some(SpecimenKind::Seb)),
            ("Test = three-point bending", Some(SpecimenKind::Seb)),
            ("Specimen: 12-3A", None),
            ("Operator: DC(T) lab", None),
            ("CMOD (mm);Force (kN)", None),
        ] {
            assert_eq!(SpecimenKind::of_preamble(line), kind, "{line}");
        }
        assert_eq!(SpecimenKind::parse("seb"), Some(SpecimenKind::Seb));
        assert_eq!(SpecimenKind::parse("disk"), None);
    }
}
