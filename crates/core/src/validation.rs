//! What a component's `validate` returns: the field at fault and what is
//! wrong with it.

/// A setting that is out of range or inconsistent: `field` is its path
/// inside the component (`segments`, `inner.step`, `variations[0]`; empty
/// when no single field is at fault) and `message` says what is wrong,
/// starting with the value, e.g. `0 must be at least 2`.
///
/// A recipe joins `field` to the component's section, so the user reads
/// `parameterisation.segments: 0 must be at least 2`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}", self.display())]
pub struct ValidationError {
    /// Path of the field inside the component; empty for the component as a whole.
    pub field: String,
    /// What is wrong, with the value.
    pub message: String,
}

impl ValidationError {
    /// An error of `field` (a path such as `inner.step`, or empty).
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        ValidationError {
            field: field.into(),
            message: message.into(),
        }
    }

    /// An error of the component as a whole, naming no field.
    pub fn whole(message: impl Into<String>) -> Self {
        Self::new("", message)
    }

    /// The same error seen from an enclosing component whose field
    /// `prefix` holds the one that failed: `step` within `inner` is
    /// `inner.step`, `[0]` within `variations` is `variations[0]`.
    #[must_use]
    pub fn within(mut self, prefix: &str) -> Self {
        self.field = join(prefix, &self.field);
        self
    }

    /// The field's path below `section` (`section.field`, or `section`
    /// alone when the error names no field).
    pub fn field_in(&self, section: &str) -> String {
        join(section, &self.field)
    }

    fn display(&self) -> String {
        if self.field.is_empty() {
            self.message.clone()
        } else {
            format!("{}: {}", self.field, self.message)
        }
    }
}

/// `outer.inner`, without a dot before an index or around an empty side.
fn join(outer: &str, inner: &str) -> String {
    if outer.is_empty() {
        inner.to_string()
    } else if inner.is_empty() {
        outer.to_string()
    } else if inner.starts_with('[') {
        format!("{outer}{inner}")
    } else {
        format!("{outer}.{inner}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn displays_field_and_message_or_the_message_alone() {
        let e = ValidationError::new("step", "0 must be in (0, 1)");
        assert_eq!(e.to_string(), "step: 0 must be in (0, 1)");
        assert_eq!(
            ValidationError::whole("no parameter").to_string(),
            "no parameter"
        );
    }

    #[test]
    fn within_prefixes_the_path() {
        let e = ValidationError::new("step", "bad").within("inner");
        assert_eq!(e.field, "inner.step");
        assert_eq!(e.clone().within("refine").field, "refine.inner.step");
        assert_eq!(
            ValidationError::new("[2]", "bad")
                .within("variations")
                .field,
            "variations[2]"
        );
        assert_eq!(ValidationError::whole("bad").within("inner").field, "inner");
        assert_eq!(e.field_in("solver"), "solver.inner.step");
        assert_eq!(ValidationError::whole("bad").field_in("solver"), "solver");
    }
}
