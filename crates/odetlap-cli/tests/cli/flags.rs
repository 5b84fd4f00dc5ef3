//! Every flag of every subcommand that takes a value, given hostile values: the binary
//! exits 0 (a correct run) or 2 with one line on stderr, never panics (101) or hangs.
//! The subcommands and their flags are read from the binary's own `--help`, so a new
//! flag is covered without editing this file; a new subcommand fails the test until it
//! has a base invocation here.

use crate::util::Dir;
use std::ffi::OsString;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Longest a run may take.
const LIMIT: Duration = Duration::from_secs(60);

/// The values every flag is given.
fn hostile() -> Vec<String> {
    let mut v: Vec<String> = ["0", "-1", "NaN", "inf", "1e300", "18446744073709551616", ""]
        .iter()
        .map(|s| s.to_string())
        .collect();
    // A huge list (40 KB, under the kernel's limit for one argument).
    v.push(vec!["1"; 20_000].join(","));
    v
}

fn help(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_odetlap"))
        .args(args)
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success(), "{args:?} --help");
    String::from_utf8(out.stdout).unwrap()
}

/// The subcommands `odetlap --help` lists.
fn subcommands() -> Vec<String> {
    let text = help(&[]);
    text.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|s| *s != "help")
        .map(str::to_string)
        .collect()
}

/// The long flags of `sub` that take a value (`--name <VALUE>`).
fn value_flags(sub: &str) -> Vec<String> {
    let mut flags: Vec<String> = help(&[sub])
        .lines()
        .filter_map(|l| {
            let l = l.trim_start();
            let l = l.strip_prefix("-o, ").unwrap_or(l);
            let rest = l.strip_prefix("--")?;
            let (name, after) = rest.split_once(' ')?;
            after.starts_with('<').then(|| format!("--{name}"))
        })
        .collect();
    flags.dedup();
    flags
}

/// Runs `odetlap args` in folder `cwd` (what a value names as a file lands there); exit
/// code (None: killed after [`LIMIT`]), stderr and time.
fn run(cwd: std::path::PathBuf, args: &[OsString]) -> (Option<i32>, String, Duration) {
    let t = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_odetlap"))
        .current_dir(cwd)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut stderr, &mut s).ok();
        s
    });
    let code = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status.code();
        }
        if t.elapsed() > LIMIT {
            child.kill().ok();
            child.wait().ok();
            break None;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    (code, reader.join().unwrap(), t.elapsed())
}

#[test]
fn every_flag_given_hostile_values_runs_or_fails_in_one_line() {
    let dir = Dir::new();
    let small = dir.write_raster("t.asc", &crate::lattice::synthetic_i16(24, 24));
    let medium = dir.write_raster("m.asc", &crate::lattice::synthetic_i16(40, 40));
    let odtl = dir.path("t.odtl");
    let back = dir.path("back.asc");
    crate::util::ok(args!["compress", &small, "-o", &odtl, "-q"]);
    crate::util::ok(args!["decompress", &odtl, "-o", &back]);
    let points = dir.path("p.csv");
    std::fs::write(&points, "1,1,5\n10,10,20\n20,5,7\n").unwrap();
    let out = |name: &str| dir.path(name).into_os_string();
    // A valid run of each subcommand, small enough to repeat hundreds of times.
    let base = |sub: &str| -> Vec<OsString> {
        match sub {
            "compress" => args!["compress", &small, "-o", out("o.odtl"), "--force", "-q"],
            "decompress" => args!["decompress", &odtl, "-o", out("o.asc"), "--force"],
            "eval" => args!["eval", &small, &back],
            "info" => args!["info", &odtl],
            "demo" => args!["demo", "--size", "24", "-q"],
            "grid" => args![
                "grid",
                "--points",
                &points,
                "--size",
                "24x24",
                "-o",
                out("o.tif"),
                "--force"
            ],
            "bench" => args!["bench", "--synthetic", "40x40", "--repeat", "1"],
            "experiment" => args!["experiment", "table2", &medium],
            other => panic!("subcommand {other}: give it a base invocation in this test"),
        }
    };
    let subs = subcommands();
    let all = if cfg!(feature = "research") { 8 } else { 6 };
    assert!(subs.len() >= all, "{subs:?}");
    let mut runs = 0;
    let mut bad = Vec::new();
    for sub in &subs {
        let b = base(sub);
        let (code, err, _) = run(dir.path(""), &b);
        assert_eq!(code, Some(0), "{sub}'s base run failed: {err}");
        for flag in value_flags(sub) {
            for value in hostile() {
                let mut a = b.clone();
                let name = if flag == "--output" { "-o" } else { &flag };
                match a.iter().position(|x| x == name) {
                    Some(i) => a[i + 1] = value.clone().into(),
                    None => {
                        a.push(flag.clone().into());
                        a.push(value.clone().into());
                    }
                }
                let (code, err, took) = run(dir.path(""), &a);
                runs += 1;
                let lines = err.lines().filter(|l| !l.trim().is_empty()).count();
                let fine = code == Some(0) || (code == Some(2) && lines == 1);
                if !fine {
                    let shown: String = value.chars().take(24).collect();
                    bad.push(format!(
                        "{sub} {flag} {shown:?}: exit {code:?} in {took:?}, stderr {err:?}"
                    ));
                }
            }
        }
    }
    // (Fewer flags without the research methods: 384 runs, 700 and more with them.)
    assert!(
        runs > if cfg!(feature = "research") { 500 } else { 300 },
        "only {runs} runs"
    );
    assert!(
        bad.is_empty(),
        "{} of {runs} runs:\n{}",
        bad.len(),
        bad.join("\n")
    );
}
