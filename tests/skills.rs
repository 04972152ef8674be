//! Skills: scenes whose application is a sequence of phases ended by monitors on what the SPG
//! estimates. The shipped skill scenes reach their final phase with the expected outcome on both
//! arms, the summary's phase list and the recording's timeline agree, every switch is bumpless;
//! the monitors fire on the first step their condition holds once armed, in small cases whose
//! answer is known beforehand; a bad application is refused naming its key.

mod common;

use std::path::Path;

use spg_core::StepReport;
use spg_workbench::runner::{self, Observer, Sample};
use spg_workbench::scene::Scene;
use spg_workbench::skill::format::{GuardSpec, PhaseSpec};
use spg_workbench::skill::{Application, Firing, Sequencer};

use common::*;

/// Runs a skill scene through `spg run` and returns its summary.
fn run_skill(name: &str) -> (serde_json::Value, std::path::PathBuf) {
    let out = temp_dir(&format!("skills-{}", name.replace('/', "-")));
    let scene = root().join("scenes").join(name);
    let run = spg(&[
        "run",
        scene.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let stem = Path::new(name).file_stem().unwrap().to_str().unwrap();
    let summary = std::fs::read_to_string(out.join(format!("{stem}.summary.json"))).unwrap();
    (
        serde_json::from_str(&summary).unwrap(),
        out.join(format!("{stem}.rrd")),
    )
}

fn phases(summary: &serde_json::Value) -> Vec<(String, f64, f64, Option<String>)> {
    summary["phases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                p["name"].as_str().unwrap().to_string(),
                p["start"].as_f64().unwrap(),
                p["end"].as_f64().unwrap(),
                p["outcome"].as_str().map(String::from),
            )
        })
        .collect()
}

#[test]
fn the_wipe_runs_its_phases_to_done_on_both_arms_and_the_recording_shows_them() {
    for scene in ["skills/wipe.toml", "skills/fr3_wipe.toml"] {
        let (summary, rrd) = run_skill(scene);
        let seen = phases(&summary);
        let names: Vec<&str> = seen.iter().map(|p| p.0.as_str()).collect();
        assert_eq!(names, ["approach", "press", "wipe", "retract"], "{scene}");
        let outcomes: Vec<Option<&str>> = seen.iter().map(|p| p.3.as_deref()).collect();
        assert_eq!(
            outcomes,
            [
                Some("touched"),
                Some("pressing"),
                Some("wiped"),
                Some("done")
            ],
            "{scene}"
        );
        assert_eq!(summary["application_outcome"], "done", "{scene}");
        // The application's end ended the run, well before the scene's bound of 30 s.
        let duration = summary["duration"].as_f64().unwrap();
        assert!(duration < 20.0, "{scene}: {duration}");
        assert!((seen[3].2 - duration).abs() < 1e-9, "{scene}: {seen:?}");
        // Phases follow each other without a gap.
        for w in seen.windows(2) {
            assert!((w[0].2 - w[1].1).abs() < 1e-9, "{scene}: {seen:?}");
        }
        // The touch came from the estimate, while the tool was on the table: the press held
        // 10 N within a newton over the wipe.
        let wipe = &summary["phases"][2];
        let wrench = wipe["tasks"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["name"] == "wrench")
            .expect("the wrench task takes part in the wipe");
        assert!(
            wrench["max_error"][0].as_f64().unwrap() < 1.0,
            "{scene}: {wrench}"
        );
        // The recording's phase series changes exactly where the summary's phases begin.
        let series = spg_record::read_series(&rrd).unwrap();
        let phase = &series["/plots/phase"];
        let mut changes = vec![(phase.times[0], phase.rows[0][0])];
        for (t, row) in phase.times.iter().zip(&phase.rows) {
            if row[0] != changes.last().unwrap().1 {
                changes.push((*t, row[0]));
            }
        }
        assert_eq!(changes.len(), seen.len(), "{scene}: {changes:?}");
        // One log line per phase switch, at the step whose monitors ended the phase (the
        // scene's only other events would be fallbacks and held steps: none here).
        let contents = spg_record::read_contents(&rrd).unwrap();
        let events = &contents["/events"].times;
        assert_eq!(events.len(), seen.len(), "{scene}: {events:?}");
        for (t, p) in events.iter().zip(&seen) {
            assert!(
                (t + 0.002 - p.2).abs() < 1e-6,
                "{scene}: {events:?} against {seen:?}"
            );
        }
        for (k, ((t, index), p)) in changes.iter().zip(&seen).enumerate() {
            assert_eq!(*index, k as f64, "{scene}");
            assert!(
                (t - p.1).abs() < 1e-6,
                "{scene}: {changes:?} against {seen:?}"
            );
        }
    }
}

#[test]
fn the_guard_fires_when_the_table_rises_into_the_tool_and_the_run_ends_backing_off() {
    for scene in ["skills/guarded.toml", "skills/fr3_guarded.toml"] {
        let (summary, _) = run_skill(scene);
        let seen = phases(&summary);
        let names: Vec<&str> = seen.iter().map(|p| p.0.as_str()).collect();
        assert_eq!(names, ["approach", "press", "wipe", "back off"], "{scene}");
        // The wipe was cut by the guard just after the table rose (t = 6 s), not by its clock.
        assert_eq!(seen[2].3.as_deref(), Some("force ceiling"), "{scene}");
        assert!(seen[2].2 > 6.0 && seen[2].2 < 6.2, "{scene}: {seen:?}");
        let ended_by = summary["phases"][2]["ended_by"].as_str().unwrap();
        assert!(
            ended_by.contains("by guard 'force ceiling': h_s.force above 18"),
            "{scene}: {ended_by}"
        );
        assert_eq!(
            summary["application_outcome"], "stopped by the force ceiling",
            "{scene}"
        );
    }
}

/// Checks every step against the one before: `q_v` continuous and `q̇_v` within `a_M ΔT`.
struct Bumpless {
    a_max: Vec<f64>,
    dt: f64,
    last: Option<(Vec<f64>, Vec<f64>)>,
    switches: usize,
    worst: f64,
}

impl Observer for Bumpless {
    fn observe(&mut self, s: &Sample<'_>) {
        let r = s.report;
        if let Some((q_v, qdot_v)) = &self.last {
            assert_eq!(&r.q_v_start, q_v, "t = {}", s.t);
            for ((now, before), a_max) in r.qdot_v.iter().zip(qdot_v).zip(&self.a_max) {
                let change = (now - before).abs() / (a_max * self.dt);
                self.worst = self.worst.max(change);
            }
        }
        self.switches += usize::from(s.transition.is_some());
        self.last = Some((r.q_v.clone(), r.qdot_v.clone()));
    }
}

#[test]
fn every_switch_of_the_skill_scenes_is_bumpless() {
    for scene in [
        "skills/wipe.toml",
        "skills/fr3_wipe.toml",
        "skills/guarded.toml",
    ] {
        let scene =
            Scene::from_text(root().join("scenes").join(scene), &scene_text(scene)).unwrap();
        let mut check = Bumpless {
            a_max: scene.spg.limits.acceleration.clone(),
            dt: scene.spg.dt,
            last: None,
            switches: 0,
            worst: 0.0,
        };
        let stats = runner::run(&scene, None, &mut [&mut check], |_, _| {}).unwrap();
        assert!(stats.ended_by_outcome, "{}", scene.name);
        // Every phase after the first began with a switch.
        let phases = scene.application.as_ref().unwrap().phases.len();
        assert!(
            check.switches >= 4 && check.switches <= phases,
            "{}",
            scene.name
        );
        assert!(
            check.worst <= 1.0 + 1e-9,
            "{}: |Δq̇_v| / a_M ΔT = {}",
            scene.name,
            check.worst
        );
    }
}

// The monitors on hand-made steps: an application compiled against Table I c's stack, fed
// reports whose numbers the test sets.

/// Table I c's scene, and the layout of its generator's report.
fn table1_c() -> (Scene, StepReport) {
    let scene = Scene::from_text(
        root().join("scenes/table1_c.toml"),
        &scene_text("table1_c.toml"),
    )
    .unwrap();
    let layout = scene.spg_generator().unwrap().report().clone();
    (scene, layout)
}

/// Compiles `[[phases]]` / `[[guards]]` TOML against Table I c.
fn application(toml_text: &str) -> Result<Application, String> {
    #[derive(serde::Deserialize)]
    struct Doc {
        phases: Vec<PhaseSpec>,
        #[serde(default)]
        guards: Vec<GuardSpec>,
    }
    let doc: Doc = toml::from_str(toml_text).map_err(|e| e.to_string())?;
    let (scene, layout) = table1_c();
    Application::build(&scene.path, &doc.phases, &doc.guards, &scene.stack, &layout)
        .map(|a| a.expect("phases given"))
        .map_err(|e| format!("{}: {}", e.key, e.reason))
}

const DT: f64 = 0.002;

/// Steps `sequencer` with reports from `at(k, report)` until a transition or `steps`; returns
/// the step and the transition.
fn first_firing(
    app: &Application,
    steps: usize,
    mut at: impl FnMut(usize, &mut StepReport),
) -> Option<(usize, spg_workbench::skill::Transition)> {
    let (_, mut report) = table1_c();
    let mut seq = Sequencer::new(app, 0.0);
    let tip = nalgebra::Vector3::zeros();
    for k in 0..steps {
        at(k, &mut report);
        let t = k as f64 * DT;
        if let Some(tr) = seq.observe(t, t + DT, &report, &tip) {
            return Some((k, tr));
        }
    }
    None
}

#[test]
fn a_time_out_fires_on_the_first_step_past_it_and_an_armed_exit_not_before_its_delay() {
    let app = application(
        r#"
        [[phases]]
        name = "a"
        [[phases.exits]]
        when = { time = { above = 0.1 } }
        outcome = "late"
        "#,
    )
    .unwrap();
    let (k, tr) = first_firing(&app, 1000, |_, _| {}).unwrap();
    let expected = (0..).find(|&k| k as f64 * DT > 0.1).unwrap();
    assert_eq!(k, expected);
    assert_eq!((tr.from, tr.to, tr.by), (0, None, Firing::Exit(0)));
    // A condition true from the start fires on the first step once armed.
    let app = application(
        r#"
        [[phases]]
        name = "a"
        [[phases.exits]]
        when = { h_s = { axis = "fz", below = 1.0 } }
        after = 0.05
        outcome = "armed"
        "#,
    )
    .unwrap();
    let (k, _) = first_firing(&app, 1000, |_, _| {}).unwrap();
    let expected = (0..).find(|&k| k as f64 * DT + 1e-12 >= 0.05).unwrap();
    assert_eq!(k, expected);
}

#[test]
fn a_held_test_fires_after_its_hold_and_a_broken_hold_starts_again() {
    let app = application(
        r#"
        [[phases]]
        name = "a"
        [[phases.exits]]
        when = { h_s = { axis = "fz", below = -5.0, for = 0.01 } }
        outcome = "touched"
        "#,
    )
    .unwrap();
    // Below from step 10; broken at step 13; below again from 14: five steps of 2 ms from 14.
    let (k, _) = first_firing(&app, 100, |k, r| {
        r.tip_wrench[2] = if k >= 10 && k != 13 { -6.0 } else { 0.0 };
    })
    .unwrap();
    assert_eq!(k, 19);
}

#[test]
fn all_needs_every_test_any_one_and_the_first_exit_that_fires_wins() {
    let app = application(
        r#"
        [[phases]]
        name = "a"
        [[phases.exits]]
        when = { all = [{ h_s = { axis = "fz", below = -5.0 } }, { sigma = { task = "wrench", row = 0, above = 3.0 } }] }
        outcome = "both"
        next = "b"
        [[phases.exits]]
        when = { any = [{ h_s = { axis = "force", above = 50.0 } }, { time = { above = 1.0 } }] }
        outcome = "either"
        [[phases]]
        name = "b"
        [[phases.exits]]
        when = { time = { above = 0.0 } }
        outcome = "done"
        "#,
    )
    .unwrap();
    let wrench = app_task_index("wrench");
    // fz below −5 from step 5, σ of the wrench's first row above 3 only from step 8.
    let (k, tr) = first_firing(&app, 1000, |k, r| {
        r.tip_wrench[2] = if k >= 5 { -6.0 } else { 0.0 };
        r.tasks[wrench].sigma[0] = if k >= 8 { 4.0 } else { 0.0 };
    })
    .unwrap();
    assert_eq!((k, tr.by, tr.to), (8, Firing::Exit(0), Some(1)));
    // A force of 60 N at step 3 fires the second exit through its `any`.
    let (k, tr) = first_firing(&app, 1000, |k, r| {
        r.tip_wrench[0] = if k >= 3 { 60.0 } else { 0.0 };
    })
    .unwrap();
    assert_eq!((k, tr.by, tr.to), (3, Firing::Exit(1), None));
}

fn app_task_index(name: &str) -> usize {
    table1_c()
        .1
        .tasks
        .iter()
        .position(|t| t.name == name)
        .unwrap()
}

#[test]
fn a_guard_preempts_the_phase_and_is_not_watched_in_its_own_fallback() {
    let app = application(
        r#"
        [[phases]]
        name = "work"
        [[phases.exits]]
        when = { h_s = { axis = "force", above = 10.0 } }
        outcome = "pushed"
        [[phases]]
        name = "retract"
        [[phases.exits]]
        when = { time = { above = 0.02 } }
        outcome = "retracted"
        [[guards]]
        name = "ceiling"
        when = { h_s = { axis = "force", above = 20.0 } }
        then = "retract"
        "#,
    )
    .unwrap();
    // 30 N at step 4: both the exit and the guard hold; the guard wins.
    let (_, mut report) = table1_c();
    let mut seq = Sequencer::new(&app, 0.0);
    let tip = nalgebra::Vector3::zeros();
    let mut seen = Vec::new();
    for k in 0..100 {
        report.tip_wrench[0] = if k >= 4 { 30.0 } else { 0.0 };
        let t = k as f64 * DT;
        if let Some(tr) = seq.observe(t, t + DT, &report, &tip) {
            seen.push((k, tr.by, tr.to));
        }
        if seq.ended() {
            break;
        }
    }
    // In the retract the force still reads 30 N: its own guard does not fire again; its time-out
    // ends the application 0.02 s after the retract began at step 5.
    let retract_end = (5..).find(|&k| (k - 5) as f64 * DT > 0.02).unwrap();
    assert_eq!(
        seen,
        [
            (4, Firing::Guard(0), Some(1)),
            (retract_end, Firing::Exit(0), None)
        ]
    );
}

#[test]
fn a_bad_application_is_refused_naming_its_key() {
    let exit = "[[phases.exits]]\nwhen = { time = { above = 1.0 } }\noutcome = \"done\"\n";
    let cases: &[(String, &str, &str)] = &[
        (
            "[[phases]]\nname = \"a\"\n[[phases.exits]]\nwhen = { time = { above = 1.0 } }\noutcome = \"x\"\nnext = \"nowhere\"\n"
            .to_string(),
            "phases[0].exits[0].next",
            "no phase 'nowhere'",
        ),
        (
            format!("[[phases]]\nname = \"a\"\ndeactivate = [\"nothing\"]\n{exit}"),
            "phases[0].deactivate[0]",
            "no task 'nothing' in the stack",
        ),
        (
            "[[phases]]\nname = \"a\"\n[[phases.exits]]\nwhen = { sigma = { task = \"wrench\", row = 3, above = 1.0 } }\noutcome = \"x\"\n"
            .to_string(),
            "phases[0].exits[0].when.sigma.row",
            "task 'wrench' has 3 rows",
        ),
        (
            "[[phases]]\nname = \"a\"\n".to_string(),
            "phases[0].exits",
            "has no exit",
        ),
        (
            format!("[[phases]]\nname = \"a\"\n{exit}[[phases]]\nname = \"b\"\n{exit}"),
            "phases[1]",
            "phase 'b' is never reached",
        ),
        (
            "[[phases]]\nname = \"a\"\n[[phases.exits]]\nwhen = { time = { above = 1.0 } }\noutcome = \"x\"\nnext = \"b\"\n\
                 [[phases]]\nname = \"b\"\n[[phases.exits]]\nwhen = { time = { above = 1.0 } }\noutcome = \"y\"\nnext = \"a\"\n"
            .to_string(),
            "phases[0].exits",
            "no exit ever ends the application",
        ),
        (
            "[[phases]]\nname = \"a\"\n[[phases.exits]]\nwhen = { time = { above = 1.0, below = 2.0 } }\noutcome = \"x\"\n"
            .to_string(),
            "phases[0].exits[0].when.time",
            "give one of `above` and `below`",
        ),
        (
            format!(
                "[[phases]]\nname = \"a\"\n{exit}[[guards]]\nname = \"g\"\nwhen = {{ time = {{ above = 1.0 }} }}\nthen = \"elsewhere\"\n"
            ),
            "guards[0].then",
            "no phase 'elsewhere'",
        ),
        (
            "[[phases]]\nname = \"a\"\n[[phases.exits]]\nwhen = { h_s = { axis = \"fw\", above = 1.0 } }\noutcome = \"x\"\n"
            .to_string(),
            "phases[0].exits[0].when.h_s.axis",
            "unknown axis 'fw'",
        ),
        (
            format!("[[phases]]\nname = \"a\"\n{exit}[[phases]]\nname = \"a\"\n{exit}"),
            "phases[1].name",
            "named twice",
        ),
    ];
    for (text, key, reason) in cases {
        let e = application(text).unwrap_err();
        assert!(
            e.starts_with(&format!("{key}: ")) && e.contains(reason),
            "{e}\n--\n{text}"
        );
    }
    // A cycle that can leave is a retry, and allowed.
    let retry = "[[phases]]\nname = \"a\"\n[[phases.exits]]\nwhen = { time = { above = 1.0 } }\noutcome = \"again\"\nnext = \"b\"\n\
                 [[phases]]\nname = \"b\"\n[[phases.exits]]\nwhen = { time = { above = 1.0 } }\noutcome = \"retry\"\nnext = \"a\"\n\
                 [[phases.exits]]\nwhen = { time = { above = 2.0 } }\noutcome = \"done\"\n";
    application(retry).unwrap();
}

#[test]
fn a_scene_file_with_a_bad_phase_is_refused_by_spg_check_with_file_key_and_reason() {
    let dir = temp_dir("skills-bad");
    let text = scene_text("skills/wipe.toml").edit("next = \"press\"", "next = \"presss\"");
    let path = write_scene(&dir, "bad.toml", &text);
    let check = spg(&["check", &path]);
    let err = String::from_utf8_lossy(&check.stderr);
    assert_eq!(check.status.code(), Some(1), "{err}");
    assert!(
        err.contains("bad.toml")
            && err.contains("phases[0].exits[0].next")
            && err.contains("no phase 'presss'"),
        "{err}"
    );
    // A phase's stack the generator refuses names the phase.
    let text = scene_text("skills/wipe.toml").edit(
        "[phases.tasks.plane]\ntarget = \"initial\"",
        "[phases.tasks.plane]\ntarget = [0.0]",
    );
    let path = write_scene(&dir, "bad_stack.toml", &text);
    let check = spg(&["check", &path]);
    let err = String::from_utf8_lossy(&check.stderr);
    assert_eq!(check.status.code(), Some(1), "{err}");
    assert!(
        err.contains("phases[1]") && err.contains("phase 'press'"),
        "{err}"
    );
}

#[test]
fn spg_step_explains_a_phase_and_its_monitors() {
    let scene = root().join("scenes/skills/wipe.toml");
    let scene = scene.to_str().unwrap();
    let o = spg(&["step", scene, "--phase", "approach", "--t", "0.1", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let phase = &json["phase"];
    assert_eq!(phase["name"], "approach");
    let monitors = phase["monitors"].as_array().unwrap();
    let names: Vec<&str> = monitors
        .iter()
        .map(|m| m["monitor"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["exit 0", "exit 1", "guard 'force ceiling'"]);
    // The touch exit is armed only 0.2 s into the phase; the time-out reads the phase's time.
    assert_eq!(monitors[0]["armed"], false);
    assert_eq!(monitors[1]["armed"], true);
    assert_eq!(monitors[1]["tests"][0]["value"], 0.1);
    assert_eq!(monitors[1]["tests"][0]["holds"], false);
    let closest = phase["closest"].as_str().unwrap();
    assert!(!closest.starts_with("exit 0"), "{closest}");
    // The approach's relative ramp, 0.1 s in: the height's target 2 mm below where it began.
    let height = json["levels"][3]["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t[0] == "height")
        .unwrap()[1][0]
        .clone();
    let (value, target) = (
        height["value"].as_f64().unwrap(),
        height["lower"].as_f64().unwrap(),
    );
    assert!((target - value - 0.002).abs() < 1e-9, "{height}");
    // In the retract, the guard that leads there is not watched.
    let o = spg(&["step", scene, "--phase", "retract", "--json"]);
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let monitors = json["phase"]["monitors"].as_array().unwrap();
    assert!(
        monitors
            .iter()
            .all(|m| m["monitor"].as_str().unwrap().starts_with("exit"))
    );
    // Unknown phases, and phases of a scene without any, are errors.
    let o = spg(&["step", scene, "--phase", "nope"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success()
            && err.contains("--phase nope: no such phase (phases: approach, press, wipe, retract)"),
        "{err}"
    );
    let table = root().join("scenes/table1_c.toml");
    let o = spg(&["step", table.to_str().unwrap(), "--phase", "approach"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("the scene has no phases"),
        "{err}"
    );
}

#[test]
fn the_hole_search_finds_the_hole_by_the_tips_drop_and_inserts_to_its_bottom() {
    // Each arm's scene: the hole's x range and its bottom (the sphere's centre 15 mm above the
    // table's top under the plate).
    for (scene, hole_x, bottom) in [
        ("skills/hole_search.toml", 0.4848..0.5248, 0.1778 + 0.015),
        (
            "skills/fr3_hole_search.toml",
            0.3269..0.3669,
            0.4353 + 0.015,
        ),
    ] {
        let (summary, rrd) = run_skill(scene);
        let seen = phases(&summary);
        let sequence: Vec<(&str, Option<&str>)> = seen
            .iter()
            .map(|p| (p.0.as_str(), p.3.as_deref()))
            .collect();
        assert_eq!(
            sequence,
            [
                ("approach", Some("touched")),
                ("press", Some("pressing")),
                ("search", Some("found")),
                ("insert", Some("inserted")),
                ("retract", Some("done")),
            ],
            "{scene}"
        );
        // The spiral reached the hole (4.5 cm from the touch-down) after more than a turn.
        let search = &seen[2];
        assert!(search.2 - search.1 > 3.0, "{scene}: {seen:?}");
        // Where the insert ended, the measured tip sat on the hole's bottom, in its 4 cm square.
        let series = spg_record::read_series(&rrd).unwrap();
        let position = &series["/plots/position"];
        let end = seen[3].2 - 0.01;
        let k = position.times.iter().position(|t| *t >= end).unwrap();
        let (x, y, z) = (
            position.rows[k][3],
            position.rows[k][4],
            position.rows[k][5],
        );
        assert!(
            hole_x.contains(&x) && (0.0..0.04).contains(&y),
            "{scene}: ({x}, {y})"
        );
        assert!((z - bottom).abs() < 2e-3, "{scene}: z = {z}");
    }
}

/// A touch that is surely a touch: on the FR3 without friction compensation, a touch test on h_s
/// that asks its friction band to clear the threshold (`surely = true`) fires only once the true
/// force is past the threshold less what the band does not count (the arm's dynamics, 1 N:
/// tests/estimate_band.rs) — 3.86 N measured at 5 N — where the plain test fired at 1.49 N.
#[test]
fn a_surely_test_waits_for_the_band_to_clear_the_threshold() {
    let dir = temp_dir("skills-surely");
    let plain = scene_text("skills/fr3_wipe.toml").edit("friction_compensation = 0.005\n", "");
    let surely = plain.edit(
        "when = { h_s = { axis = \"fz\", below = -5.0 } }",
        "when = { h_s = { axis = \"fz\", below = -5.0, surely = true } }",
    );
    let touch = |name: &str, text: &str| {
        let scene = write_scene(&dir, &format!("{name}.toml"), text);
        let out = dir.join(name);
        let run = spg(&["run", &scene, "--out", out.to_str().unwrap(), "--quiet"]);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        let summary: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join(format!("{name}.summary.json"))).unwrap(),
        )
        .unwrap();
        let seen = phases(&summary);
        assert_eq!(seen[0].3.as_deref(), Some("touched"), "{name}: {seen:?}");
        let series = spg_record::read_series(&out.join(format!("{name}.rrd"))).unwrap();
        let f = &series["/plots/contact_force"];
        let at = f.times.iter().position(|t| *t >= seen[0].2).unwrap();
        let r = &f.rows[at];
        (seen[0].2, (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt())
    };
    let (t_plain, f_plain) = touch("plain", &plain);
    let (t_surely, f_surely) = touch("surely", &surely);
    println!(
        "touched at {t_plain:.3} s with {f_plain:.2} N, surely at {t_surely:.3} s with {f_surely:.2} N"
    );
    assert!(t_surely > t_plain, "{t_surely} against {t_plain}");
    assert!(f_surely >= 5.0 - 1.0 - 0.5, "{f_surely} N");
    std::fs::remove_dir_all(&dir).unwrap();
}
