//! Every figure from a real results file: the small recipe is run in
//! process, then each figure must be a valid PNG / SVG of its size, and the
//! Markdown table must carry the results' numbers.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

// Link the plugins so their typetag names are registered.
use equifinal_arm1dof as _;
use equifinal_plot::{
    DEFAULT_FIG3_CASE, FIG3_SIZE, FIG5_SIZE, Format, PlotError, draw_all, fig3, fig4, fig4_size,
    fig5, table_markdown,
};
use equifinal_recipe::{LoadedRecipe, Reference, Results};
use equifinal_solvers as _;

/// The small recipe's results, computed once for all tests.
fn results() -> &'static Results {
    static R: OnceLock<Results> = OnceLock::new();
    R.get_or_init(|| {
        let recipe = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/small.toml");
        LoadedRecipe::load(&recipe)
            .expect("small recipe loads")
            .run(1, None, &())
            .expect("small recipe runs")
    })
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("equifinal-plot-it-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Checks the PNG signature and IHDR, then decodes the whole image.
fn check_png(path: &Path, size: (u32, u32)) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    assert_eq!(&bytes[12..16], b"IHDR");
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    assert_eq!((w, h), size, "{}", path.display());
    let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), size);
    // Not blank: some pixels are dark (text, lines).
    assert!(buf.chunks(3).any(|p| p.iter().all(|&c| c < 64)));
}

/// Parses the SVG as XML, checks its root and size, returns the text.
fn check_svg(path: &Path, size: (u32, u32)) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text)
        .unwrap_or_else(|e| panic!("{} is not XML: {e}", path.display()));
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg");
    let dim = |a: &str| root.attribute(a).unwrap().parse::<u32>().unwrap();
    assert_eq!((dim("width"), dim("height")), size, "{}", path.display());
    text
}

fn check(path: &Path, size: (u32, u32)) {
    match path.extension().and_then(|e| e.to_str()) {
        Some("png") => check_png(path, size),
        Some("svg") => {
            check_svg(path, size);
        }
        other => panic!("unexpected extension {other:?}"),
    }
}

#[test]
fn draw_all_writes_every_figure_in_both_formats() {
    let r = results();
    let dir = temp_dir("all");
    let files = draw_all(r, &dir, &Format::ALL).unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "fig3.svg", "fig3.png", "fig4.svg", "fig4.png", "fig5.svg", "fig5.png"
        ]
    );
    for f in &files {
        assert!(f.starts_with(&dir));
        let size = match &f.file_stem().unwrap().to_string_lossy()[..] {
            "fig3" => FIG3_SIZE,
            "fig4" => fig4_size(r.table.len()),
            _ => FIG5_SIZE,
        };
        check(f, size);
    }
    let svg = check_svg(&dir.join("fig5.svg"), FIG5_SIZE);
    for text in [
        "(a) command",
        "(f) final-position error",
        "μc −20 %",
        "121 points",
    ] {
        assert!(svg.contains(text), "fig5 shows {text:?}");
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn each_figure_can_be_drawn_for_any_case() {
    let r = results();
    let dir = temp_dir("each");
    let p = fig3(r, "inertia/maximise", &dir.join("f3"), Format::Svg).unwrap();
    assert_eq!(p, dir.join("f3.svg"));
    let text = check_svg(&p, FIG3_SIZE);
    assert!(text.contains("J −20 %") && text.contains("current I (A)"));
    let p = fig5(r, "inertia", &dir.join("f5-inertia"), Format::Png).unwrap();
    check_png(&p, FIG5_SIZE);
    let p = fig4(r, &dir.join("sub/f4"), Format::Png).unwrap();
    check_png(&p, fig4_size(r.table.len()));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn missing_cases_are_named_and_skipped() {
    let r = results();
    let dir = temp_dir("missing");
    match fig3(r, "viscous_friction/minimise", &dir.join("x"), Format::Svg) {
        Err(PlotError::MissingCase { case, known, .. }) => {
            assert_eq!(case, "viscous_friction/minimise");
            assert!(known.contains(DEFAULT_FIG3_CASE));
        }
        other => panic!("expected MissingCase, got {other:?}"),
    }
    let err = fig5(r, "viscous_friction", &dir.join("x"), Format::Svg).unwrap_err();
    assert!(
        err.to_string().contains("viscous_friction/minimise"),
        "{err}"
    );
    assert!(!dir.join("x.svg").exists());

    // Without the Coulomb friction cases only Fig. 4 is drawn.
    let mut only_inertia = r.clone();
    only_inertia
        .cases
        .retain(|c| !c.name.starts_with("coulomb_friction"));
    let files = draw_all(&only_inertia, &dir, &[Format::Png]).unwrap();
    assert_eq!(files, vec![dir.join("fig4.png")]);

    // An empty table draws nothing at all.
    let mut nothing = only_inertia.clone();
    nothing.cases.clear();
    nothing.table.clear();
    assert!(draw_all(&nothing, &dir, &Format::ALL).unwrap().is_empty());
    assert!(matches!(
        fig4(&nothing, &dir.join("y"), Format::Svg),
        Err(PlotError::NoData { .. })
    ));
    std::fs::remove_dir_all(dir).unwrap();
}

/// The numbers of one table row: `(E_min, E_max, f)` and, if present,
/// the reference's.
type Parsed = (Vec<Option<f64>>, String);

fn parse_rows(md: &str) -> Vec<Parsed> {
    md.lines()
        .filter(|l| l.starts_with("| `"))
        .map(|l| {
            let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
            let name = cells[0].trim_matches('`').to_string();
            let nums = cells[1..]
                .iter()
                .map(|c| {
                    if *c == "—" {
                        None
                    } else {
                        Some(c.parse().unwrap())
                    }
                })
                .collect();
            (nums, name)
        })
        .collect()
}

/// `shown` is `value` to the four significant digits of the table.
fn same(shown: Option<f64>, value: Option<f64>) {
    match (shown, value) {
        (None, None) => {}
        (Some(s), Some(v)) => assert!(
            (s - v).abs() <= 5.0001e-4 * v.abs().max(1e-300),
            "table shows {s}, results hold {v}"
        ),
        other => panic!("table and results disagree: {other:?}"),
    }
}

#[test]
fn the_markdown_table_carries_the_results_numbers() {
    let mut r = results().clone();
    let md = table_markdown(&r);
    let rows = parse_rows(&md);
    assert_eq!(rows.len(), r.table.len());
    assert!(!md.contains("ref."), "no references in the small recipe");
    for ((nums, name), row) in rows.iter().zip(&r.table) {
        assert_eq!(name, &row.parameter);
        assert_eq!(nums.len(), 3);
        same(nums[0], row.e_min);
        same(nums[1], row.e_max);
        same(nums[2], row.f);
    }

    // With references: printed exactly, beside this run's numbers.
    r.table[0].reference = Some(Reference {
        parameter: r.table[0].parameter.clone(),
        e_min: Some(0.0002),
        e_max: Some(0.1164),
        f: Some(0.9987),
        source: "paper Table II".into(),
    });
    let md = table_markdown(&r);
    assert!(md.contains("Reference values (ref.): paper Table II."));
    let rows = parse_rows(&md);
    assert_eq!(rows[0].0[3..], [Some(0.0002), Some(0.1164), Some(0.9987)]);
    assert_eq!(rows[1].0[3..], [None, None, None]);
    same(rows[1].0[0], r.table[1].e_min);

    // Fig. 4 draws the reference bar too.
    let dir = temp_dir("ref");
    let p = fig4(&r, &dir.join("fig4"), Format::Svg).unwrap();
    let text = check_svg(&p, fig4_size(r.table.len()));
    assert!(text.contains("paper Table II"));
    std::fs::remove_dir_all(dir).unwrap();
}
