//! The `shieldsim` binary run as a process: outputs, exit codes and messages.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn shieldsim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_shieldsim")).args(args).output().expect("runs shieldsim")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn fixture() -> String {
    repo().join("tests/fixtures/rng20240601.csv").display().to_string()
}

fn temp_csv(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shieldsim-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

const A: &str = "G[0,210] F[0,90] (x <= 1 | y >= 2)";
const B: &str =
    "F[0,60] G[0,10] (x >= 0) & F[150,180] G[0,10] (y >= 0) & G[0,190] F[0,110] (x - y <= 0.5)";
const C: &str = "(x >= 0) U[0,50] (y >= 0)";

#[test]
fn robustness_at_zero_matches_the_reference_values() {
    for (formula, want) in
        [(A, 2.9109162750011652), (B, -0.7744169085039386), (C, 0.4693207943802901)]
    {
        let o = shieldsim(&["robustness", formula, "--trace", &fixture(), "--at", "0"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let got: f64 = stdout(&o).trim().parse().unwrap();
        assert!((got - want).abs() <= 1e-12, "{formula}: {got} vs {want}");
    }
}

#[test]
fn one_value_per_defined_time() {
    let strict = shieldsim(&["robustness", A, "--trace", &fixture()]);
    assert!(strict.status.success());
    assert_eq!(stdout(&strict).lines().count(), 1000 - 300);
    let truncated = shieldsim(&["robustness", A, "--trace", &fixture(), "--truncate"]);
    let lines: Vec<String> = stdout(&truncated).lines().map(str::to_owned).collect();
    assert_eq!(lines.len(), 1000);
    assert_eq!(lines[..700], stdout(&strict).lines().map(str::to_owned).collect::<Vec<_>>()[..]);
    // Near the end the G window is cut: values stay finite here, and print round-trip.
    for l in &lines {
        let v: f64 = l.parse().unwrap();
        assert_eq!(&v.to_string(), l);
    }
    let f = shieldsim(&["robustness", "F[5,9] (x >= 0)", "--trace", &fixture(), "--truncate"]);
    assert_eq!(stdout(&f).lines().last(), Some("-inf"));
}

#[test]
fn check_prints_the_normalised_formula_and_horizon() {
    let o = shieldsim(&["check", "always[0,210] eventually[0,90] (charger1 or charger2)"]);
    assert!(o.status.success());
    assert_eq!(
        stdout(&o),
        "formula: G[0,210] F[0,90] (charger1 | charger2)\nhorizon: 300\nsignals: charger1, charger2\n"
    );
}

/// Exit code 2, a message containing every `needle`, and no panic.
fn fails_with(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "missing {n:?} in:\n{err}");
    }
}

#[test]
fn bad_formulas_exit_2_with_a_caret() {
    fails_with(
        &shieldsim(&["check", "G[0,10 x >= 0"]),
        &["expected ']' after interval bound", "1 | G[0,10 x >= 0", "^"],
    );
    fails_with(
        &shieldsim(&["check", "G[9,3] x"]),
        &["interval [9,3]: upper bound below lower bound"],
    );
    fails_with(&shieldsim(&["check", "G[0,99999999999] x"]), &["too large"]);
    fails_with(&shieldsim(&["check", ""]), &["empty formula"]);
    // (A single argument is limited to 128 KiB on Linux.)
    let deep = format!("{}x >= 0{}", "(".repeat(50_000), ")".repeat(50_000));
    fails_with(&shieldsim(&["check", &deep]), &["nested too deeply"]);
    fails_with(
        &shieldsim(&[
            "robustness",
            "F[0,5] (chargr1 >= 0)",
            "--trace",
            temp_csv("c.csv", "charger1\n1\n").to_str().unwrap(),
        ]),
        &["unknown signal 'chargr1' (did you mean 'charger1'?)", "^^^^^^^"],
    );
}

#[test]
fn bad_traces_exit_2_naming_file_line_and_column() {
    let bad = temp_csv("bad.csv", "t,x,y\n0,1,2\n1,3,abc\n");
    fails_with(
        &shieldsim(&["robustness", C, "--trace", bad.to_str().unwrap()]),
        &["bad.csv:3:3", "'abc' is not a number", "column 'y'"],
    );
    let nan = temp_csv("nan.csv", "x,y\n1,2\nNaN,3\n");
    fails_with(
        &shieldsim(&["robustness", C, "--trace", nan.to_str().unwrap()]),
        &["nan.csv:3:1", "not a finite number"],
    );
    let ragged = temp_csv("ragged.csv", "x,y\n1,2\n3\n");
    fails_with(
        &shieldsim(&["robustness", C, "--trace", ragged.to_str().unwrap()]),
        &["ragged.csv:3", "1 fields, but the header has 2"],
    );
    let empty = temp_csv("empty.csv", "");
    fails_with(
        &shieldsim(&["robustness", C, "--trace", empty.to_str().unwrap()]),
        &["empty.csv:1", "no header"],
    );
    let dup = temp_csv("dup.csv", "x,x\n1,2\n");
    fails_with(
        &shieldsim(&["robustness", C, "--trace", dup.to_str().unwrap()]),
        &["dup.csv:1", "'x' appears twice"],
    );
    fails_with(
        &shieldsim(&["robustness", C, "--trace", "/nonexistent/trace.csv"]),
        &["/nonexistent/trace.csv"],
    );
    let short = temp_csv("short.csv", "x,y\n1,2\n");
    fails_with(
        &shieldsim(&["robustness", C, "--trace", short.to_str().unwrap()]),
        &["trace too short", "truncated"],
    );
    fails_with(
        &shieldsim(&["robustness", C, "--trace", &fixture(), "--at", "5000", "--truncate"]),
        &["outside the trace"],
    );
    fails_with(&shieldsim(&["robustness", C, "--trace", &fixture(), "--at", "-1"]), &["'-1'"]);
}

#[test]
fn rollout_json_has_the_design_keys() {
    let o = shieldsim(&[
        "rollout",
        "--scenario",
        "case1",
        "--episodes",
        "20",
        "--policy",
        "goal",
        "--shield",
        "exact",
        "--threads",
        "2",
        "--seed",
        "0",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    for key in [
        "episodes",
        "steps",
        "satisfaction_rate",
        "violations",
        "mean_return",
        "max_lateness_steps",
        "min_barrier",
        "mean_slack",
        "intervention_rate",
        "steps_per_second",
        "wall_seconds",
        "threads",
        "seed",
        "scenario",
        "shield",
        "policy",
    ] {
        assert!(text.contains(&format!("\"{key}\":")), "missing {key} in {text}");
    }
    assert!(text.contains("\"satisfaction_rate\":1.0"), "{text}");
    assert!(text.contains("\"episodes\":20,"));
    assert_eq!(text.lines().count(), 1);
    // Unshielded, the greedy learner misses the charging windows.
    let o = shieldsim(&[
        "rollout",
        "--scenario",
        "case1",
        "--episodes",
        "20",
        "--policy",
        "goal",
        "--shield",
        "none",
        "--json",
    ]);
    assert!(stdout(&o).contains("\"satisfaction_rate\":0.0"), "{}", stdout(&o));
}

#[test]
fn check_scenario_prints_tasks_and_plan() {
    let o = shieldsim(&["check", "--scenario", "case2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("task 0:   F[0,60] G[0,10] target1"), "{text}");
    assert!(text.contains("visit target2    window [150, 180], hold 10"), "{text}");
    let o = shieldsim(&["check", "--scenario", "case1"]);
    let text = stdout(&o);
    assert!(text.contains("agent:    u_max 0.2 d_max 0.04 (uniform_disc disturbance)"), "{text}");
    assert!(text.contains("margin 1.000e-9 qp_margin 0.05"), "{text}");
    assert!(
        text.contains(
            "target:   charger1 disc of radius 0.5, v_max 0.03, shuttle (1, 1.5) <-> (9, 1.5) at 0.03 m/step"
        ),
        "{text}"
    );
    // A formula that starts with a minus sign is a formula, not an option.
    let o = shieldsim(&["check", "-x > -1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).starts_with("formula: -x > -1"), "{}", stdout(&o));
}

#[test]
fn malformed_scenarios_exit_2_with_file_line_and_reason() {
    let dir = repo().join("tests/fixtures/scenarios");
    for (file, needle) in [
        ("unknown_key.toml", "unknown_key.toml:16:1: unknown field `speed`"),
        ("wrong_type.toml", "wrong_type.toml:7:11: invalid type"),
        ("missing_spec.toml", "missing_spec.toml:1:1: missing field `spec`"),
        ("unknown_region.toml", "unknown_region.toml:8:38: spec: unknown region 'chargr2'"),
    ] {
        let path = dir.join(file).display().to_string();
        fails_with(&shieldsim(&["rollout", "--scenario", &path, "--episodes", "1"]), &[needle]);
        fails_with(&shieldsim(&["check", "--scenario", &path]), &[needle]);
    }
    fails_with(
        &shieldsim(&["rollout", "--scenario", "case9"]),
        &["case9: no such file, and not a built-in preset (case1, case2)"],
    );
}

#[cfg(unix)]
#[test]
fn ctrl_c_stops_a_rollout_with_a_summary_and_a_complete_mcap_file() {
    use std::process::Stdio;
    let dir = std::env::temp_dir().join(format!("shieldsim-sigint-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mcap = dir.join("run.mcap");
    let child = Command::new(env!("CARGO_BIN_EXE_shieldsim"))
        .args([
            "rollout",
            "--scenario",
            "case1",
            "--episodes",
            "100000000",
            "--threads",
            "2",
            "--json",
            "--mcap",
        ])
        .arg(&mcap)
        .args(["--mcap-episodes", "2"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let status = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert!(text.contains("\"interrupted\":true"), "{text}");
    // The file was finished: it ends with the MCAP magic after a footer.
    let bytes = std::fs::read(&mcap).unwrap();
    assert!(bytes.len() > 1000 && bytes.ends_with(b"\x89MCAP0\r\n"), "{} bytes", bytes.len());
}

/// Counts out of range are usage errors, before anything starts (a hundred thousand threads
/// would bring the machine down, a trillion episodes would exhaust its memory).
#[test]
fn counts_out_of_range_exit_2() {
    fails_with(
        &shieldsim(&["rollout", "--threads", "0"]),
        &["invalid value '0' for '--threads <THREADS>': 0 is not in 1..=256"],
    );
    fails_with(&shieldsim(&["rollout", "--threads", "100000", "--episodes", "2"]), &["1..=256"]);
    fails_with(&shieldsim(&["rollout", "--episodes", "0"]), &["0 is not in 1..=100000000"]);
    fails_with(
        &shieldsim(&["rollout", "--episodes", "18446744073709551615"]),
        &["is not in 1..=100000000"],
    );
    fails_with(&shieldsim(&["batch", "--envs", "1000000000000"]), &["is not in 1..=1048576"]);
    fails_with(
        &shieldsim(&["rollout", "--mcap-episodes", "3"]),
        &["the following required arguments were not provided", "--mcap <FILE>"],
    );
}

/// An error's cause is printed once, even when the error's own text already includes it.
#[test]
fn error_messages_say_each_cause_once() {
    let o = shieldsim(&["robustness", "x > 0", "--trace", "no-such-trace.csv"]);
    fails_with(&o, &["error: no-such-trace.csv: "]);
    let err = stderr(&o);
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    // A start that no draw makes feasible: the rollout's error, said once, with what to change.
    let path = temp_csv(
        "hopeless.toml",
        &include_str!("../../../scenarios/case1.toml")
            .replacen("G[0,210] F[0,90] (charger1 | charger2)", "F[0,3] charger2", 1)
            .replacen("max_draws = 1000", "max_draws = 3", 1),
    );
    let o = shieldsim(&["rollout", "--scenario", &path.display().to_string(), "--episodes", "1"]);
    fails_with(
        &o,
        &["episode 0: no feasible start found in 3 draws", "raise agent.start.max_draws"],
    );
    let err = stderr(&o);
    assert_eq!(err.matches("no feasible start").count(), 1, "{err}");
}

#[test]
fn a_region_to_avoid_that_can_reach_a_target_is_refused_unless_best_effort_is_asked_for() {
    let path = repo().join("tests/fixtures/scenarios/obstacle_on_target.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let o = shieldsim(&["rollout", "--scenario", path.to_str().unwrap(), "--episodes", "10"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("'crate'") && err.contains("'dock'"), "{err}");
    assert!(err.contains("best-effort"), "{err}");
    // Asked for, it runs, and the summary says what is not covered.
    let best = temp_csv(
        "best_effort.toml",
        &text.replace("[reward]", "[shield]\nguarantee = \"best-effort\"\n\n[reward]"),
    );
    let o =
        shieldsim(&["rollout", "--scenario", best.to_str().unwrap(), "--episodes", "10", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(j["guarantee"], "best-effort");
    let l = j["limitations"].as_array().unwrap();
    assert!(
        l.iter()
            .any(|m| m.as_str().unwrap().contains("'crate'")
                && m.as_str().unwrap().contains("'dock'")),
        "{l:?}"
    );
    // The other modes prove nothing, and say so.
    let o = shieldsim(&[
        "rollout",
        "--scenario",
        best.to_str().unwrap(),
        "--episodes",
        "10",
        "--shield",
        "none",
        "--json",
    ]);
    let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(j["guarantee"], "none");
}

#[test]
fn robustness_with_a_sampling_period_reads_bounds_in_time() {
    let csv =
        temp_csv("timed.csv", "t,req,gnt\n0,0.1,0.3\n0.5,4,0.12\n1,0.78,3.5\n1.5,0,0\n2.2,5,4\n");
    let csv = csv.to_str().unwrap();
    let run = |args: &[&str]| {
        let mut all = vec!["robustness", "--trace", csv, "--truncate"];
        all.extend_from_slice(args);
        shieldsim(&all)
    };
    // The same bounds in seconds, in milliseconds, and in steps of 0.5 s.
    let seconds = run(&["(req >= 3) -> F[0.5s:1s] (gnt >= 3)", "--period", "0.5", "--with-time"]);
    assert!(seconds.status.success(), "{}", stderr(&seconds));
    let ms = run(&["(req >= 3) -> F[500:1000] (gnt >= 3)", "--period", "0.5", "--unit", "ms"]);
    let steps = run(&["(req >= 3) -> F[1,2] (gnt >= 3)"]);
    let (text, ms, steps) = (stdout(&seconds), stdout(&ms), stdout(&steps));
    let values: Vec<&str> = text.lines().map(|l| l.split_once(',').unwrap().1).collect();
    let times: Vec<&str> = text.lines().map(|l| l.split(',').next().unwrap()).collect();
    assert_eq!(times, ["0", "0.5", "1", "1.5", "2.2"]);
    assert_eq!(values, ms.lines().collect::<Vec<_>>());
    assert_eq!(values, steps.lines().collect::<Vec<_>>());
    // The irregular last step is reported; the values are those of the sample index.
    assert!(stderr(&seconds).contains("1 of 4 time steps differ from the period 0.5 s"));
    // A bound between two samples, and a time without a period, are errors with a caret.
    let between = run(&["F[0.7s,1s] (gnt >= 3)", "--period", "0.5"]);
    assert_eq!(between.status.code(), Some(2));
    assert!(stderr(&between).contains("not a whole number of sampling periods"));
    assert!(stderr(&between).contains("^^^^"));
    let no_period = run(&["F[1s,2s] gnt"]);
    assert!(stderr(&no_period).contains("no sampling period"), "{}", stderr(&no_period));
}

#[test]
fn robustness_in_rtamt_meaning() {
    // RTAMT's until leaves the left side out at the witness: here only the witness fails it.
    let csv = temp_csv("rtamt.csv", "x,y\n1,-1\n-1,2\n3,-4\n");
    let csv = csv.to_str().unwrap();
    let run = |args: &[&str]| {
        let mut all =
            vec!["robustness", "(x >= 0) until[0,1] (y >= 0)", "--trace", csv, "--at", "0"];
        all.extend_from_slice(args);
        shieldsim(&all)
    };
    assert_eq!(stdout(&run(&[])).trim(), "-1");
    assert_eq!(stdout(&run(&["--rtamt"])).trim(), "1");
    let iff = shieldsim(&["robustness", "x iff y", "--trace", csv, "--rtamt"]);
    assert_eq!(iff.status.code(), Some(2));
    assert!(stderr(&iff).contains("(a implies b) and (b implies a)"), "{}", stderr(&iff));
}

/// Best effort runs from every start outside the regions to avoid: a sampled start no draw of
/// which is proven takes the draw of the largest barrier, a fixed start with a negative
/// barrier loads, and the summary counts the proven episodes (none here).
#[test]
fn best_effort_runs_from_starts_it_cannot_prove_and_counts_them() {
    let hopeless = include_str!("../../../scenarios/case1.toml")
        .replacen("G[0,210] F[0,90] (charger1 | charger2)", "F[0,3] charger2", 1)
        .replacen("max_draws = 1000", "max_draws = 3", 1)
        .replacen("[shield]", "[shield]\nguarantee = \"best-effort\"", 1);
    assert!(hopeless.contains("best-effort") && hopeless.contains("max_draws = 3"));
    let path = temp_csv("hopeless_best_effort.toml", &hopeless);
    let args = ["rollout", "--scenario", path.to_str().unwrap(), "--episodes", "4"];
    let o = shieldsim(&[&args[..], &["--json"]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!((j["episodes"].as_u64(), j["proven_episodes"].as_u64()), (Some(4), Some(0)));
    assert_eq!(j["violations"], 4, "F[0,3] from far away cannot be met");
    assert_eq!(j["mean_start_draws"], 3.0);
    let o = shieldsim(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("proven starts       0 of 4 (4 run as best effort"),
        "{}",
        stdout(&o)
    );
    // A fixed start with a negative barrier: refused asking for a proof, run under best effort.
    let fixed = include_str!("../../../scenarios/case1.toml").replacen(
        "G[0,210] F[0,90] (charger1 | charger2)",
        "F[0,3] charger2",
        1,
    );
    let start = fixed.lines().find(|l| l.trim_start().starts_with("start")).unwrap().to_owned();
    let fixed = fixed.replacen(&start, "start = { type = \"fixed\", position = [1.0, 9.0] }", 1);
    let proven = temp_csv("fixed_hopeless.toml", &fixed);
    let o = shieldsim(&["check", "--scenario", proven.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("barrier there is"), "{}", stderr(&o));
    let best = temp_csv(
        "fixed_best_effort.toml",
        &fixed.replacen("[shield]", "[shield]\nguarantee = \"best-effort\"", 1),
    );
    let o =
        shieldsim(&["rollout", "--scenario", best.to_str().unwrap(), "--episodes", "2", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Every condition of the proof holds (the scenario's guarantee), but not from this start.
    let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!((j["proven_episodes"].as_u64(), j["guarantee"].as_str()), (Some(0), Some("proven")));
}
