//! Checks shared by the unit tests: figure files are real PNG and SVG of
//! the expected size.

use std::path::{Path, PathBuf};

/// A fresh directory under the system's temporary directory, removed when
/// dropped.
pub(crate) fn temp_dir(name: &str) -> Scratch {
    let dir =
        std::env::temp_dir().join(format!("equifinal-plot-unit-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    Scratch(dir)
}

/// A temporary directory, removed when dropped (tests leave nothing behind).
pub(crate) struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Decodes the PNG at `path` and checks its size.
pub(crate) fn check_png(path: &Path, size: (u32, u32)) {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut reader = png::Decoder::new(file).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), size, "{}", path.display());
}

/// Parses the SVG at `path`, checks its root's size and returns its text.
pub(crate) fn check_svg(path: &Path, size: (u32, u32)) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg");
    let dim = |a: &str| root.attribute(a).unwrap().parse::<u32>().unwrap();
    assert_eq!((dim("width"), dim("height")), size, "{}", path.display());
    text
}
