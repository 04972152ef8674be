//! A recording reads back with what was logged, and the same data writes the same bytes.

use spg_record::{Recorder, read_contents};

fn write(path: &std::path::Path) {
    let mut r = Recorder::create(path, "spg-workbench-test", "roundtrip").unwrap();
    r.log_static(
        "world/box",
        &re_sdk_types::archetypes::Boxes3D::from_half_sizes([(0.1, 0.2, 0.3)]),
    )
    .unwrap();
    for k in 0..500 {
        let t = k as f64 * 0.002;
        r.scalar("plots/sine", t, (t * 3.0).sin());
        r.transform("world/link", t, [t, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]);
    }
    r.log_at(
        "events",
        0.5,
        &re_sdk_types::archetypes::TextLog::new("half way"),
    )
    .unwrap();
    r.finish().unwrap();
}

#[test]
fn recordings_read_back_and_are_byte_identical() {
    let dir = std::env::temp_dir().join(format!("spg-record-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (a, b) = (dir.join("a.rrd"), dir.join("b.rrd"));
    write(&a);
    write(&b);
    let contents = read_contents(&a).unwrap();
    assert_eq!(contents["/plots/sine"].rows, 500, "{contents:?}");
    assert_eq!(contents["/world/link"].rows, 500);
    assert!(contents["/world/box"].has_static);
    assert_eq!(contents["/events"].rows, 1);
    let same = std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap();
    // On failure both files stay for a look (the folder is removed only after success).
    assert!(
        same,
        "not byte-identical: {} and {}",
        a.display(),
        b.display()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn stepwise_series_keep_the_ends_of_constant_stretches_and_poses_only_their_changes() {
    let path = std::env::temp_dir().join(format!("spg-record-stepwise-{}.rrd", std::process::id()));
    let mut r = Recorder::create(&path, "spg-workbench-test", "stepwise").unwrap();
    // 1 until t = 3, then a ramp 2, 3, then constant 3 to the end (t = 6).
    let values = [1.0, 1.0, 1.0, 1.0, 2.0, 3.0, 3.0];
    for (k, v) in values.iter().enumerate() {
        r.stepwise("plots/bound", k as f64, &[*v, -*v]);
        r.transform(
            "world/fixed",
            k as f64,
            [1.0, 2.0, 3.0],
            [0.0, 0.0, 0.0, 1.0],
        );
        r.transform(
            "world/moving",
            k as f64,
            [*v, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        );
    }
    r.finish().unwrap();
    let series = spg_record::read_series(&path).unwrap();
    let bound = &series["/plots/bound"];
    assert_eq!(bound.times, [0.0, 3.0, 4.0, 5.0, 6.0]);
    let firsts: Vec<f64> = bound.rows.iter().map(|r| r[0]).collect();
    assert_eq!(firsts, [1.0, 1.0, 2.0, 3.0, 3.0]);
    assert_eq!(bound.rows[2], [2.0, -2.0]);
    let contents = read_contents(&path).unwrap();
    assert_eq!(contents["/world/fixed"].rows, 1);
    // 1, 2, 3: three distinct poses.
    assert_eq!(contents["/world/moving"].rows, 3);
    let poses = spg_record::read_poses(&path).unwrap();
    let moving = &poses["/world/moving"];
    assert_eq!(moving.times, [0.0, 4.0, 5.0]);
    let xs: Vec<f32> = moving.translations.iter().map(|t| t[0]).collect();
    assert_eq!(xs, [1.0, 2.0, 3.0]);
    assert_eq!(moving.quaternions, [[0.0, 0.0, 0.0, 1.0]; 3]);
    assert_eq!(poses["/world/fixed"].translations, [[1.0, 2.0, 3.0]]);
    assert!(
        !poses.contains_key("/plots/bound"),
        "only rows with a translation and a rotation"
    );
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn every_kind_of_row_is_written_with_its_time_and_an_id_of_its_own() {
    let path = std::env::temp_dir().join(format!("spg-record-kinds-{}.rrd", std::process::id()));
    let mut r = Recorder::create(&path, "spg-workbench-test", "kinds").unwrap();
    for k in 0..4 {
        let t = k as f64 * 0.25;
        r.scalars("plots/pair", t, &[t, -t]);
        r.transform("world/link", t, [t, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]);
        r.arrow("world/arrow", t, [0.0; 3], [t, 1.0, 0.0]);
    }
    // Every buffered scalar counts: 4 × 2 values, 4 poses, 4 arrows.
    assert_eq!(r.buffered_rows(), 8 + 4 + 4);
    r.flush().unwrap();
    assert_eq!(r.buffered_rows(), 0);
    r.log_at(
        "events",
        1.5,
        &re_sdk_types::archetypes::TextLog::new("late"),
    )
    .unwrap();
    r.scalar("plots/pair_after_flush", 2.0, 1.0);
    r.finish().unwrap();

    let contents = read_contents(&path).unwrap();
    assert_eq!(contents["/events"].times, [1.5]);
    assert_eq!(contents["/world/arrow"].rows, 4);
    assert_eq!(contents["/world/arrow"].times, [0.0, 0.25, 0.5, 0.75]);
    assert_eq!(contents["/world/link"].times, [0.0, 0.25, 0.5, 0.75]);
    assert_eq!(contents["/plots/pair_after_flush"].times, [2.0]);
    // The recording's name is a static property.
    assert!(contents["/__properties"].has_static, "{contents:?}");
    let mut ids: Vec<u128> = contents.values().flat_map(|c| c.row_ids.clone()).collect();
    let rows: usize = contents.values().map(|c| c.rows).sum();
    assert_eq!(ids.len(), rows);
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), rows, "row ids repeat");
    std::fs::remove_file(&path).unwrap();
}

/// What a viewer receives is checked against a running one in `tests/live_viewer.rs`; here no
/// viewer listens, and every message meant for one is accounted for.
#[test]
fn without_a_viewer_every_message_meant_for_it_is_queued_or_counted_as_dropped() {
    // No viewer listens on this port: messages are queued and counted, never delivered.
    let live = spg_record::LiveStream::connect("rerun+http://127.0.0.1:9/proxy").unwrap();
    let path = std::env::temp_dir().join(format!("spg-record-live-{}.rrd", std::process::id()));
    let mut r = Recorder::create(&path, "spg-workbench-test", "live").unwrap();
    r.attach(live);
    let layout = spg_record::blueprint_messages("spg-workbench-test", "live").unwrap();
    let layout_messages = layout.len() as u64;
    r.send_live(layout);
    r.scalar("plots/x", 0.0, 1.0);
    r.log_at(
        "events",
        0.5,
        &re_sdk_types::archetypes::TextLog::new("hello"),
    )
    .unwrap();
    let finished = r.finish().unwrap();
    let report = finished
        .live
        .expect("the live stream comes back")
        .finish(std::time::Duration::from_millis(200));
    // Store info, the name, the layout, the event, the series.
    assert_eq!(
        report.queued + report.dropped,
        4 + layout_messages,
        "{report}"
    );
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn the_viewer_layout_holds_the_3d_view_and_the_plots() {
    let path = std::env::temp_dir().join(format!("spg-record-layout-{}.rbl", std::process::id()));
    spg_record::write_blueprint(&path, "spg-workbench-test", "layout").unwrap();
    let contents = read_contents(&path).unwrap();
    let views = contents
        .keys()
        .filter(|k| k.starts_with("/view/") && !k.ends_with("/ViewContents"))
        .count();
    // The 3D view, 10 plots — τ_s, h_s, tool position, tank, contact force, h_s beside its
    // band and the contact, slack, QP iterations, other tasks, the application's phase — and
    // the log of events and phase switches.
    assert_eq!(views, 12, "{:?}", contents.keys());
    assert!(contents.contains_key("/viewport"));
    let messages = spg_record::blueprint_messages("spg-workbench-test", "layout").unwrap();
    let chunks = messages
        .iter()
        .filter(|m| matches!(m, re_sdk::log::LogMsg::ArrowMsg(..)))
        .count();
    assert!(chunks >= 9, "{chunks} chunks for the live viewer");
    assert!(
        messages.iter().all(|m| {
            matches!(m, re_sdk::log::LogMsg::BlueprintActivationCommand(_))
                || m.store_id().kind() == re_sdk::StoreKind::Blueprint
        }),
        "only the blueprint store's messages"
    );
    assert!(
        matches!(
            messages.last(),
            Some(re_sdk::log::LogMsg::BlueprintActivationCommand(_))
        ),
        "the layout is activated last"
    );
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn a_live_report_says_what_was_sent_dropped_and_delivered() {
    let report = |dropped: u64, delivered: Result<(), String>| spg_record::LiveReport {
        url: "rerun+http://127.0.0.1:9876/proxy".into(),
        queued: 12,
        dropped,
        delivered,
    };
    assert_eq!(
        report(0, Ok(())).to_string(),
        "live viewer rerun+http://127.0.0.1:9876/proxy: 12 messages sent, all delivered"
    );
    assert_eq!(
        report(1, Err("gone".into())).to_string(),
        "live viewer rerun+http://127.0.0.1:9876/proxy: 12 messages sent, 1 dropped (the viewer \
         did not keep up), not all delivered: gone"
    );
}
