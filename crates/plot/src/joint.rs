//! How a joint's position and its errors are named on axes and in
//! captions, and the unit of the objective E.

use equifinal_core::Joint;

/// Position units whose joints turn (positions named θ); others slide (x).
const ANGULAR: [&str; 4] = ["rad", "mrad", "deg", "°"];

/// The texts that name one joint of a plant in a figure.
pub(crate) struct JointAxis {
    /// The joint's name, if the plant has several (one-joint captions
    /// name none).
    name: Option<String>,
    /// Unit of the joint's position, e.g. `rad` or `m` (may be empty).
    unit: String,
    /// Symbol of the position: `θ` for an angular unit, `x` otherwise.
    symbol: &'static str,
}

/// ` (unit)` to follow an axis or column name, or nothing for an empty unit.
pub(crate) fn paren(unit: &str) -> String {
    if unit.is_empty() {
        String::new()
    } else {
        format!(" ({unit})")
    }
}

impl JointAxis {
    /// The axes of every joint of `joints`, in order.
    pub fn all(joints: &[Joint]) -> Vec<JointAxis> {
        let many = joints.len() > 1;
        joints
            .iter()
            .map(|j| JointAxis {
                name: many.then(|| j.name.clone()),
                unit: j.unit.clone(),
                symbol: if ANGULAR.contains(&j.unit.as_str()) {
                    "θ"
                } else {
                    "x"
                },
            })
            .collect()
    }

    /// A panel caption: `(a) command`, or `(a) elbow: command` when the
    /// plant has several joints.
    pub fn caption(&self, letter: &str, what: &str) -> String {
        match &self.name {
            Some(name) => format!("{letter} {name}: {what}"),
            None => format!("{letter} {what}"),
        }
    }

    /// Axis description of the position, e.g. `position θ (rad)`.
    pub fn position(&self) -> String {
        format!("position {}{}", self.symbol, paren(&self.unit))
    }

    /// Axis description of the final-position error, e.g.
    /// `θ_rest − goal (rad)`.
    pub fn error(&self) -> String {
        format!("{}_rest − goal{}", self.symbol, paren(&self.unit))
    }

    /// Axis description of the position's offset from the goal in
    /// thousandths of the unit, e.g. `θ − goal (mrad)`.
    pub fn offset_milli(&self) -> String {
        format!("{} − goal{}", self.symbol, paren(&self.milli()))
    }

    /// Axis description of the error in thousandths of the unit, e.g.
    /// `error (mrad)`.
    pub fn error_milli(&self) -> String {
        format!("error{}", paren(&self.milli()))
    }

    /// A thousandth of the unit: `mrad`, `mm`, or `10⁻³` without a unit.
    fn milli(&self) -> String {
        if self.unit.is_empty() {
            "10⁻³".into()
        } else {
            format!("m{}", self.unit)
        }
    }
}

/// The unit of the objective E: the joints' position unit if they share
/// one, else none (empty).
pub(crate) fn error_unit(joints: &[Joint]) -> String {
    let mut units = joints.iter().map(|j| j.unit.as_str());
    match units.next() {
        Some(first) if units.all(|u| u == first) => first.to_string(),
        _ => String::new(),
    }
}

/// `value unit`, or `value` alone for an empty unit.
pub(crate) fn with_unit(value: &str, unit: &str) -> String {
    if unit.is_empty() {
        value.to_string()
    } else {
        format!("{value} {unit}")
    }
}

/// The letter of panel `i` (from 0): `(a)`, `(b)`, …, then `(27)`, … past `z`.
pub(crate) fn letter(i: usize) -> String {
    match u8::try_from(i).ok().filter(|&i| i < 26) {
        Some(i) => format!("({})", char::from(b'a' + i)),
        None => format!("({})", i + 1),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_joint_texts_name_no_joint_and_keep_rad() {
        let arm = &JointAxis::all(&[Joint::new("joint", "rad")])[0];
        assert_eq!(arm.caption("(a)", "command"), "(a) command");
        assert_eq!(arm.position(), "position θ (rad)");
        assert_eq!(arm.error(), "θ_rest − goal (rad)");
        assert_eq!(arm.offset_milli(), "θ − goal (mrad)");
        assert_eq!(arm.error_milli(), "error (mrad)");
    }

    #[test]
    fn several_joints_are_named_in_their_units() {
        let axes = JointAxis::all(&[Joint::new("slide", "m"), Joint::new("wrist", "")]);
        assert_eq!(axes[0].caption("(c)", "command"), "(c) slide: command");
        assert_eq!(axes[0].position(), "position x (m)");
        assert_eq!(axes[0].error_milli(), "error (mm)");
        assert_eq!(axes[1].position(), "position x");
        assert_eq!(axes[1].offset_milli(), "x − goal (10⁻³)");
    }

    #[test]
    fn e_has_a_unit_only_when_the_joints_share_one() {
        let rad = Joint::new("a", "rad");
        assert_eq!(error_unit(&[rad.clone(), rad.clone()]), "rad");
        assert_eq!(error_unit(&[rad, Joint::new("b", "m")]), "");
        assert_eq!(with_unit("0.1", "rad"), "0.1 rad");
        assert_eq!(with_unit("0.1", ""), "0.1");
    }

    #[test]
    fn panels_are_lettered_from_a() {
        assert_eq!(letter(0), "(a)");
        assert_eq!(letter(5), "(f)");
        assert_eq!(letter(25), "(z)");
        assert_eq!(letter(26), "(27)");
    }
}
