//! Sharded runs merge into exactly the file an unsharded run writes.

use std::path::{Path, PathBuf};

use equifinal::recipe::{LoadedRecipe, Results, Shard, merge};

// Link the plugins so their types are registered.
use equifinal::arm1dof as _;
use equifinal::solvers as _;

fn recipe() -> LoadedRecipe {
    LoadedRecipe::load(Path::new("tests/data/sweep.toml")).expect("valid recipe")
}

/// The results as JSON without the fields that vary from run to run.
fn comparable(r: &Results) -> String {
    let mut v = serde_json::to_value(r).unwrap();
    let obj = v.as_object_mut().unwrap();
    obj.remove("timing");
    for case in obj["cases"].as_array_mut().unwrap() {
        case.as_object_mut().unwrap().remove("wall_time_s");
    }
    serde_json::to_string_pretty(&v).unwrap()
}

#[test]
fn merging_n_shards_equals_the_unsharded_run() {
    let recipe = recipe();
    let whole = recipe.run(2, None, &()).unwrap();
    assert_eq!(
        whole.cases.len(),
        8,
        "2 points × 2 parameters × 2 directions"
    );
    let sweep = whole.sweep.as_ref().expect("a sweep table");
    assert_eq!(sweep.points.len(), 2);
    assert!(
        sweep
            .points
            .iter()
            .all(|p| p.table.iter().all(|r| r.f.is_some()))
    );
    for n in [1, 2, 3, 7] {
        let parts: Vec<(PathBuf, Results)> = (0..n)
            .map(|k| {
                let shard = Shard { index: k, count: n };
                let part = recipe.run(1, Some(shard), &()).unwrap();
                assert_eq!(part.shard, Some(shard));
                (PathBuf::from(format!("part{k}.json")), part)
            })
            .collect();
        let sizes: usize = parts.iter().map(|(_, p)| p.cases.len()).sum();
        assert_eq!(sizes, 8, "{n} shards hold every case once");
        let merged = merge(&parts).unwrap();
        assert_eq!(comparable(&merged), comparable(&whole), "{n} shards");
    }
}

#[test]
fn merge_refuses_missing_doubled_and_foreign_shards() {
    let recipe = recipe();
    let part = |k, n| {
        let shard = Shard { index: k, count: n };
        (
            PathBuf::from(format!("p{k}of{n}.json")),
            recipe.run(1, Some(shard), &()).unwrap(),
        )
    };
    let (a, b, c) = (part(0, 3), part(1, 3), part(2, 3));
    let msg = |parts: &[(PathBuf, Results)]| merge(parts).unwrap_err().to_string();
    assert!(msg(&[a.clone(), b.clone()]).contains("shard 2/3 is missing"));
    assert!(msg(&[a.clone(), b.clone(), b.clone()]).contains("shard 1/3 is also in"));
    let mut foreign = c.clone();
    foreign.1.seed += 1;
    assert!(msg(&[a.clone(), b.clone(), foreign]).contains("is not from the same recipe"));
    let other_count = part(0, 2);
    assert!(msg(&[a.clone(), b.clone(), other_count]).contains("expected one of 3"));
    let mut whole = recipe.run(1, None, &()).unwrap();
    assert!(msg(&[(PathBuf::from("whole.json"), whole.clone())]).contains("is not a shard"));
    whole.shard = Some(Shard { index: 0, count: 1 });
    let mut doubled = whole.clone();
    doubled.cases.push(doubled.cases[0].clone());
    assert!(msg(&[(PathBuf::from("d.json"), doubled)]).contains("in more than one shard"));
    assert!(merge(&[a, b, c]).is_ok());
}

#[test]
fn shard_syntax_is_checked() {
    assert_eq!("2/7".parse::<Shard>(), Ok(Shard { index: 2, count: 7 }));
    for bad in ["7/7", "1", "a/b", "0/0", "-1/3"] {
        assert!(bad.parse::<Shard>().is_err(), "{bad}");
    }
}
