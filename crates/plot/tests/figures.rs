//! Every figure from a real results file: the small recipe is run in
//! process, then each figure must be a valid PNG / SVG of its size, and the
//! Markdown table must carry the results' numbers.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

// Link the plugins so their typetag names are registered.
use equifinal_arm1dof as _;
use equifinal_plot::{
    DEFAULT_FIG3_CASE, FIG3_SIZE, FIG5_SIZE, Format, PlotError, draw_all, fig3, fig3_size, fig4,
    fig4_size, fig5, fig5_size, table_markdown,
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
    assert!(text.contains("(a) command") && text.contains("position θ (rad)"));
    assert!(!text.contains("holding"), "a horizontal arm holds zero");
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

/// A recipe on the two-joint test plant (`hold` is its holding command,
/// per joint), small enough to run in a second.
fn two_mass_recipe(hold: [f64; 2]) -> String {
    format!(
        r#"name = "two-masses"
seed = 5

[plant]
type = "test_two_masses"
hold = {hold:?}

[actuator]
type = "current"
max_current = 2.0

[task]
start = [0.0, 0.0]
goal = [0.5, -0.3]
stroke_time = 1.0

[parameterisation]
type = "piecewise_constant"
segments = 4

[objective]
type = "rms"

[solver]
type = "sqp"

[search]
starts = 2

[study]
parameters = ["coulomb_friction"]
directions = ["minimise", "maximise"]
"#
    )
}

/// The two-joint recipe's results, holding 0.2 A on the left motor and
/// −0.22 A on the right one after the stroke (under the friction of every
/// variant), computed once.
fn two_mass_results() -> &'static Results {
    static R: OnceLock<Results> = OnceLock::new();
    R.get_or_init(|| {
        let text = two_mass_recipe([0.2, -0.22]);
        LoadedRecipe::from_text(Path::new("two-masses.toml"), text)
            .expect("two-mass recipe loads")
            .run(1, None, &())
            .expect("two-mass recipe runs")
    })
}

#[test]
fn two_joint_figures_have_panels_per_joint() {
    let r = two_mass_results();
    assert_eq!(r.joints.len(), 2);
    let dir = temp_dir("two");
    let files = draw_all(r, &dir, &Format::ALL).unwrap();
    assert_eq!(files.len(), 6, "{files:?}");
    for f in &files {
        let size = match &f.file_stem().unwrap().to_string_lossy()[..] {
            "fig3" => fig3_size(2),
            "fig4" => fig4_size(r.table.len()),
            _ => fig5_size(2),
        };
        check(f, size);
    }
    // Taller by a block per joint, as wide; one joint keeps the old size.
    assert_eq!(fig3_size(1), FIG3_SIZE);
    assert_eq!(fig5_size(1), FIG5_SIZE);
    assert_eq!(FIG3_SIZE, (800, 620));
    assert_eq!(FIG5_SIZE, (800, 1040));
    assert!(fig3_size(2).1 > FIG3_SIZE.1 && fig3_size(2).0 == FIG3_SIZE.0);
    assert!(fig5_size(2).1 > FIG5_SIZE.1 && fig5_size(2).0 == FIG5_SIZE.0);

    let svg = check_svg(&dir.join("fig3.svg"), fig3_size(2));
    for text in [
        "(a) left: command",
        "(b) left: motions of the five models",
        "(c) right: command",
        "(d) right: motions of the five models",
        "position x (m)",
        "holding 0.200 A",
        "holding −0.220 A",
    ] {
        assert!(svg.contains(text), "fig3 shows {text:?}");
    }
    assert!(!svg.contains("rad"), "no joint of this plant is in rad");
    let svg = check_svg(&dir.join("fig5.svg"), fig5_size(2));
    for text in [
        "(a) left: command",
        "(f) left: final-position error",
        "(g) right: command",
        "(j) right: motions of the five models",
        "(l) right: final-position error",
        "x_rest − goal (m)",
        "minimised: E = ",
    ] {
        assert!(svg.contains(text), "fig5 shows {text:?}");
    }
    // E covers both joints, in their shared unit; the allowable error is
    // the paper's in rad, so it is not drawn for metres.
    let svg = check_svg(&dir.join("fig4.svg"), fig4_size(r.table.len()));
    assert!(svg.contains("final-position error E (m)"));
    assert!(!svg.contains("allowable error"));
    let md = table_markdown(r);
    assert!(md.contains("| E_min (m) | E_max (m) |"), "{md}");
    std::fs::remove_dir_all(dir).unwrap();
}

/// The points of the SVG polylines stroked in `colour`, in drawing order.
fn polylines(svg: &str, colour: &str) -> Vec<Vec<(f64, f64)>> {
    let doc = roxmltree::Document::parse(svg).unwrap();
    doc.descendants()
        .filter(|n| n.has_tag_name("polyline") && n.attribute("stroke") == Some(colour))
        .map(|n| {
            n.attribute("points")
                .unwrap()
                .split_whitespace()
                .map(|p| {
                    let (x, y) = p.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect()
        })
        .collect()
}

#[test]
fn the_holding_command_is_drawn_through_the_run_out() {
    let r = two_mass_results();
    let case = r.case(DEFAULT_FIG3_CASE).unwrap();
    assert_eq!(case.holding_command, [0.2, -0.22]);
    let dir = temp_dir("hold");
    let p = fig3(r, DEFAULT_FIG3_CASE, &dir.join("f3"), Format::Svg).unwrap();
    let svg = check_svg(&p, fig3_size(2));
    // The command polylines (one per joint): a flat pair of points per
    // set point, then the holding command from t_f to the axis' end.
    let lines = polylines(&svg, "#1E50A0");
    assert_eq!(lines.len(), 2, "one command line per joint");
    let segments = case.z.len() / 2;
    for (j, line) in lines.iter().enumerate() {
        assert_eq!(line.len(), 2 * segments + 2);
        let levels = &case.z[j * segments..(j + 1) * segments];
        // Pixel height of a command value, from the two most distant levels.
        let (lo, hi) = (0..segments).fold((0, 0), |(lo, hi), k| {
            (
                if levels[k] < levels[lo] { k } else { lo },
                if levels[k] > levels[hi] { k } else { hi },
            )
        });
        let (y_lo, y_hi) = (line[2 * lo].1, line[2 * hi].1);
        let pixel = |u: f64| y_lo + (u - levels[lo]) * (y_hi - y_lo) / (levels[hi] - levels[lo]);
        let [(x0, y0), (x1, y1)] = [line[2 * segments], line[2 * segments + 1]];
        assert_eq!(y0, y1, "the holding command is constant");
        assert!(x1 > x0, "and lasts through the run-out");
        let hold = case.holding_command[j];
        assert!((y0 - pixel(hold)).abs() <= 1.5, "joint {j}: at {hold} A");
        assert!((y0 - pixel(0.0)).abs() >= 4.0, "joint {j}: not at zero");
    }
    std::fs::remove_dir_all(dir).unwrap();
}

/// A two-joint test plant: two equal masses on rough rails, each pushed by
/// its own linear motor (one signal channel each), exact in closed form for
/// piecewise-constant commands. Each holds `hold[j]` after the stroke, a
/// force too weak to break the friction, so it acts like a pendulum's
/// nonzero holding command without moving the masses at rest.
mod two_masses {
    use equifinal_core::autodiff::{phi1, phi2};
    use equifinal_core::{
        Actuator, Joint, Joints, MotorConstants, Outcome, Parameter, Plant, Signal, SimError,
        State, Task,
    };
    use serde::{Deserialize, Serialize};

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    pub struct TwoMasses {
        /// Each moving mass, kg.
        pub mass: f64,
        /// Coulomb friction force on each, N.
        pub coulomb_friction: f64,
        /// Motor force constant, N/A.
        pub force_constant: f64,
        /// The holding command of each motor, A.
        pub hold: [f64; 2],
    }

    impl Default for TwoMasses {
        fn default() -> Self {
            TwoMasses {
                mass: 2.0,
                coulomb_friction: 1.5,
                force_constant: 5.0,
                hold: [0.0; 2],
            }
        }
    }

    /// One mass: position, speed, stuck.
    #[derive(Clone, Copy)]
    struct Mass {
        x: f64,
        v: f64,
        stuck: bool,
    }

    /// `m·v' = gain·u − damping·v − F_c·sign(v)`, sticking while
    /// `|gain·u| ≤ F_c`.
    struct Model {
        mass: f64,
        friction: f64,
        gain: f64,
        damping: f64,
    }

    impl Model {
        fn new(values: &[f64], actuator: &dyn Actuator, runout: bool) -> Result<Self, SimError> {
            if values.len() != 3 || values.iter().any(|v| !v.is_finite()) || values[0] <= 0.0 {
                return Err(SimError::InvalidParameter(format!("bad values {values:?}")));
            }
            let motor = MotorConstants {
                torque_constant: values[2],
                gear_ratio: 1.0,
            };
            let law = if runout {
                actuator.runout_torque_law(&motor)
            } else {
                actuator.torque_law(&motor)
            };
            Ok(Model {
                mass: values[0],
                friction: values[1],
                gain: law.gain,
                damping: law.damping,
            })
        }

        /// Advances by `duration` (may be infinite) under command `u`;
        /// returns the time into the step at which the mass came to rest.
        fn advance(&self, s: &mut Mass, u: f64, duration: f64) -> Option<f64> {
            let force = self.gain * u;
            let mut elapsed = 0.0;
            loop {
                if s.stuck {
                    if force.abs() <= self.friction {
                        return Some(elapsed);
                    }
                    s.stuck = false;
                }
                let remaining = duration - elapsed;
                if remaining <= 0.0 {
                    return None;
                }
                let dir = if s.v != 0.0 {
                    s.v.signum()
                } else {
                    force.signum()
                };
                let (a, b) = (
                    (force - dir * self.friction) / self.mass,
                    -self.damping / self.mass,
                );
                let accel = a + b * s.v;
                let stop = (s.v != 0.0 && accel * s.v < 0.0).then(|| {
                    let delta = -s.v / accel;
                    if b == 0.0 {
                        delta
                    } else {
                        (b * delta).ln_1p() / b
                    }
                });
                let t = match stop {
                    Some(t) if t < remaining => t,
                    _ if remaining.is_infinite() => return None,
                    _ => remaining,
                };
                s.x += s.v * t + accel * t * t * phi2(b * t);
                s.v += accel * t * phi1(b * t);
                elapsed += t;
                if stop == Some(t) {
                    s.v = 0.0;
                    s.stuck = true;
                }
            }
        }
    }

    fn check(signal: &Signal) -> Result<(), SimError> {
        if signal.degree() > 0 || signal.channels != 2 || !signal.is_consistent() {
            return Err(SimError::Unsupported(
                "two masses take a two-channel, piecewise-constant command".into(),
            ));
        }
        Ok(())
    }

    /// Mass `j`, from rest at its start, at each of `times` (increasing).
    fn states(
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
        j: usize,
        times: &[f64],
    ) -> Result<Vec<Mass>, SimError> {
        let (stroke, runout) = (
            Model::new(values, actuator, false)?,
            Model::new(values, actuator, true)?,
        );
        let mut s = Mass {
            x: task.start[j],
            v: 0.0,
            stuck: true,
        };
        let mut t = 0.0;
        let mut out = Vec::with_capacity(times.len());
        for &ts in times {
            while t < ts {
                let k = signal.breaks.partition_point(|&b| b <= t) - 1;
                let (u, end, m) = if t < signal.duration() {
                    (signal.channel_piece(j, k)[0], signal.breaks[k + 1], &stroke)
                } else {
                    (signal.hold[j], f64::INFINITY, &runout)
                };
                let to = ts.min(end);
                m.advance(&mut s, u, to - t);
                t = to;
            }
            out.push(s);
        }
        Ok(out)
    }

    /// Mass `j` at the end of the stroke, where it rests, and when.
    fn end_and_rest(
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
        j: usize,
    ) -> Result<(Mass, f64, f64), SimError> {
        let tf = signal.duration();
        let end = states(values, actuator, signal, task, j, &[tf])?[0];
        let mut rest = end;
        let after = Model::new(values, actuator, true)?
            .advance(&mut rest, signal.hold[j], f64::INFINITY)
            .filter(|&t| t <= task.runout.max_duration)
            .ok_or(SimError::NoRest {
                max_duration: task.runout.max_duration,
            })?;
        Ok((end, rest.x, tf + after))
    }

    equifinal_core::register!(plant "test_two_masses");

    #[typetag::serde(name = "test_two_masses")]
    impl Plant for TwoMasses {
        fn joints(&self) -> Vec<Joint> {
            vec![Joint::new("left", "m"), Joint::new("right", "m")]
        }

        fn parameters(&self) -> Vec<Parameter> {
            let p = |name: &str, symbol: &str, nominal, unit: &str| Parameter {
                name: name.into(),
                symbol: symbol.into(),
                nominal,
                unit: unit.into(),
                may_vary: true,
            };
            vec![
                p("mass", "m", self.mass, "kg"),
                p("coulomb_friction", "F_c", self.coulomb_friction, "N"),
                p("force_constant", "k_f", self.force_constant, "N/A"),
            ]
        }

        fn holding_command(
            &self,
            _values: &[f64],
            _actuator: &dyn Actuator,
            _task: &Task,
        ) -> Result<Joints, SimError> {
            Ok(Joints::from(self.hold))
        }

        fn simulate(
            &self,
            values: &[f64],
            actuator: &dyn Actuator,
            signal: &Signal,
            task: &Task,
        ) -> Result<Outcome, SimError> {
            check(signal)?;
            let (ea, ra, ta) = end_and_rest(values, actuator, signal, task, 0)?;
            let (eb, rb, tb) = end_and_rest(values, actuator, signal, task, 1)?;
            let end = State {
                position: [ea.x, eb.x].into(),
                speed: [ea.v, eb.v].into(),
            };
            Ok(Outcome {
                end_of_stroke: end.clone(),
                constraint_state: end,
                rest_position: [ra, rb].into(),
                rest_time: ta.max(tb),
            })
        }

        fn sample(
            &self,
            values: &[f64],
            actuator: &dyn Actuator,
            signal: &Signal,
            task: &Task,
            times: &[f64],
        ) -> Result<Vec<State>, SimError> {
            check(signal)?;
            let a = states(values, actuator, signal, task, 0, times)?;
            let b = states(values, actuator, signal, task, 1, times)?;
            Ok(a.iter()
                .zip(&b)
                .map(|(a, b)| State {
                    position: [a.x, b.x].into(),
                    speed: [a.v, b.v].into(),
                })
                .collect())
        }

        fn validate(&self) -> Result<(), equifinal_core::ValidationError> {
            if self.mass > 0.0 && self.coulomb_friction >= 0.0 && self.force_constant > 0.0 {
                Ok(())
            } else {
                Err(equifinal_core::ValidationError::whole(format!(
                    "bad settings {self:?}"
                )))
            }
        }
    }
}
