//! Draws every figure of a results file: `cargo run -p equifinal-plot
//! --example draw -- RESULTS.json OUT_DIR [--every-parameter]`; with the
//! flag, also Fig. 5 for every parameter of the table (`fig5-NAME`).

use std::path::Path;

use equifinal_arm1dof as _;
use equifinal_plot::{Format, draw_all, fig5, table_markdown};
use equifinal_recipe::Results;
use equifinal_solvers as _;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (results, out, every) = match args.as_slice() {
        [r, o] => (r, o, false),
        [r, o, flag] if flag == "--every-parameter" => (r, o, true),
        _ => return Err("usage: draw RESULTS.json OUT_DIR [--every-parameter]".into()),
    };
    let results = Results::read(Path::new(results))?;
    let out = Path::new(out);
    for path in draw_all(&results, out, &Format::ALL)? {
        println!("{}", path.display());
    }
    if every {
        for row in &results.table {
            let name = format!("fig5-{}", row.parameter.replace('+', "-"));
            for format in Format::ALL {
                match fig5(&results, &row.parameter, &out.join(&name), format) {
                    Ok(path) => println!("{}", path.display()),
                    Err(e) => eprintln!("skipped: {e}"),
                }
            }
        }
    }
    print!("{}", table_markdown(&results));
    Ok(())
}
