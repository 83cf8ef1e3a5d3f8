//! Tests of the MCAP logs: crash safety, topics, schemas and the scene.
use super::cloud::write_point_cloud_to;
use super::store::{CHECKPOINT_OP, END_LEN, MAGIC, TRAILER_LEN, end_footer};
use super::track::{desired_orientation, metrics};
use super::*;

/// Every JSON schema written uses one `type` string per field (Foxglove's parser rejects a
/// type list) and no `null`.
fn single_typed(v: &Value) -> bool {
    match v {
        Value::Object(m) => m
            .iter()
            .all(|(k, v)| (k != "type" || v.is_string()) && v != &Value::Null && single_typed(v)),
        Value::Array(a) => a.iter().all(single_typed),
        _ => true,
    }
}

#[test]
fn custom_schemas_are_single_typed() {
    assert!(single_typed(&metrics_schema()));
    assert!(single_typed(&serde_json::from_str(STRING_SCHEMA).unwrap()));
    let mut rec = hd2_core::track::StepRecord {
        index: 0,
        t: 0.5,
        x: Vector3::zeros(),
        x_desired: Vector3::zeros(),
        axis: Vector3::z(),
        tracking_error: 0.0,
        closure_error_midpoint: 0.0,
        closure_error_axis_angle: 0.0,
        closure_error_attachment: 0.0,
        sigma_min: 0.0,
        sigma_max: 1.0,
        condition: f64::INFINITY,
    };
    let m = metrics(&rec, 500_000_000);
    assert!(m.get("condition").is_none() && m["sigma_max"] == json!(1.0));
    rec.condition = 3.0;
    assert_eq!(metrics(&rec, 0)["condition"], json!(3.0));
    // The message and its schema are the record's fields, by the record's own schema: a
    // scalar as a number, a vector as {x, y, z}.
    let m = metrics(&rec, 0);
    let props = metrics_schema()["properties"].as_object().unwrap().clone();
    let keys: Vec<&String> = m.as_object().unwrap().keys().collect();
    assert_eq!(keys, props.keys().collect::<Vec<_>>());
    assert_eq!(props.len(), 1 + 12);
    assert_eq!(m["t"], json!(0.5));
    assert_eq!(m["axis"], json!({"x": 0.0, "y": 0.0, "z": 1.0}));
    assert_eq!(props["x_desired"], vec3_schema());
}

#[test]
fn decimate_keeps_the_ends_and_the_bound() {
    let pts: Vec<_> = (0..2501)
        .map(|i| Vector3::new(f64::from(i), 0.0, 0.0))
        .collect();
    let d = decimate(&pts, 1000);
    assert!(d.len() <= 1001 && d[0] == pts[0] && d.last() == pts.last());
    assert_eq!(decimate(&pts[..3], 1000).len(), 3);
}

/// What a SIGKILL leaves is what is on disk at that moment: after every finished chunk a
/// valid MCAP (every flushed message reads, no summary), never the chunk in progress; after
/// `complete` the real summary.
#[test]
fn durable_file_is_valid_between_chunks() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.mcap");
    let file = DurableFile::new(File::create(&path).unwrap());
    let end = file.end();
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .create(file)
        .unwrap();
    let ch = w.add_channel(0, "/x", "json", &BTreeMap::new()).unwrap();
    let send = |w: &mut mcap::Writer<DurableFile>, i: u32| {
        let header = MessageHeader {
            channel_id: ch,
            sequence: i,
            log_time: u64::from(i),
            publish_time: u64::from(i),
        };
        w.write_to_known_channel(&header, b"{}").unwrap();
    };
    let on_disk = || {
        let bytes = std::fs::read(&path).unwrap();
        let mut n = 0;
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            m.unwrap();
            n += 1;
        }
        (n, mcap::Summary::read(&bytes).unwrap().is_none())
    };
    for i in 0..10 {
        send(&mut w, i);
    }
    checkpoint(&mut w, &end).unwrap();
    assert_eq!(on_disk(), (10, true));
    for i in 10..15 {
        send(&mut w, i); // the chunk in progress stays in memory
    }
    assert_eq!(on_disk(), (10, true));
    w.flush().unwrap(); // a flush without a checkpoint puts nothing on disk
    assert_eq!(on_disk(), (10, true));
    checkpoint(&mut w, &end).unwrap();
    assert_eq!(on_disk(), (15, true));
    w.finish().unwrap();
    let mut file = w.into_inner();
    file.complete().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert!(bytes.ends_with(MAGIC));
    assert_eq!(
        mcap::Summary::read(&bytes)
            .unwrap()
            .unwrap()
            .stats
            .unwrap()
            .message_count,
        15
    );
    // The writer may only seek within what is not on disk yet.
    assert!(file.seek(std::io::SeekFrom::Start(0)).is_err());
}

/// Every write and cut a [`DurableFile`] makes, in order: `(offset, Some(bytes))` a write,
/// `(len, None)` a cut.
#[derive(Default)]
struct Recorder(Vec<(u64, Option<Vec<u8>>)>);

impl Store for Recorder {
    fn write_at(&mut self, offset: u64, bytes: &[u8]) -> std::io::Result<()> {
        self.0.push((offset, Some(bytes.to_vec())));
        Ok(())
    }

    fn set_len(&mut self, len: u64) -> std::io::Result<()> {
        self.0.push((len, None));
        Ok(())
    }

    fn sync(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// What a reader gets from `image`, the way `mcap.reader` reads it: the footer from the end,
/// every message by a linear scan, and, when the footer points to a summary, its count
/// (which must agree). `(messages, has a summary)`.
fn readable(image: &[u8]) -> Result<(u64, bool), String> {
    let footer = mcap::read::footer(image).map_err(|e| format!("footer: {e}"))?;
    // `footer` reads the record's fields only; `mcap.reader` also checks its opcode and length.
    if image[image.len() - END_LEN..image.len() - 28] != end_footer()[..9] {
        return Err("the file does not end with a footer record".into());
    }
    let mut n = 0;
    for m in mcap::MessageStream::new(image).map_err(|e| e.to_string())? {
        m.map_err(|e| format!("scan: {e}"))?;
        n += 1;
    }
    if footer.summary_start != 0 {
        let summary = mcap::Summary::read(image)
            .map_err(|e| format!("summary: {e}"))?
            .ok_or("no summary")?;
        let count = summary.stats.ok_or("no statistics")?.message_count;
        if count != n {
            return Err(format!("the summary counts {count} messages, a scan {n}"));
        }
    }
    Ok((n, footer.summary_start != 0))
}

/// Replays a [`Recorder`]'s writes as a `SIGKILL` could leave the file: after every cut, and
/// inside every write but the first after each page it reaches (where the kernel can stop a
/// killed writer). `state(i, image, piece)` sees each state (`piece`: inside write `i`).
/// Returns the final image.
fn replay(writes: &[(u64, Option<Vec<u8>>)], mut state: impl FnMut(usize, &[u8], bool)) -> Vec<u8> {
    let mut image: Vec<u8> = Vec::new();
    for (i, (at, op)) in writes.iter().enumerate() {
        match op {
            None => {
                image.truncate(*at as usize);
                state(i, &image, false);
            }
            Some(bytes) => {
                let (start, stop) = (*at as usize, *at as usize + bytes.len());
                let mut from = start;
                while from < stop {
                    let to = ((from / 4096 + 1) * 4096).min(stop);
                    if image.len() < to {
                        image.resize(to, 0);
                    }
                    image[from..to].copy_from_slice(&bytes[from - start..to - start]);
                    from = to;
                    if i > 0 {
                        state(i, &image, true);
                    }
                }
            }
        }
    }
    image
}

/// Issue 14 (CI of 2026-12-15): a `SIGKILL` during the overwrite of the provisional trailer
/// left a file whose end was the middle of a chunk. Here a log of 100 checkpoints over
/// incompressible messages (chunks of many pages, trailers at every page offset) is replayed
/// write by write and, inside each write, page by page (where the kernel can stop a killed
/// writer): from the end of the first write on, every state reads as a valid MCAP whose
/// messages are those of a checkpoint, never fewer than before; the last one has the summary.
#[test]
fn a_kill_at_any_page_of_any_write_leaves_a_valid_file() {
    let file = DurableFile::new(Recorder::default());
    let end = file.end();
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .create(file)
        .unwrap();
    let ch = w.add_channel(0, "/x", "raw", &BTreeMap::new()).unwrap();
    let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
    let mut sent = 0u32;
    let mut counts = vec![0u64];
    checkpoint(&mut w, &end).unwrap();
    for k in 0..100u32 {
        for _ in 0..1 + (k * 7) % 13 {
            let len = 100 + (sent as usize * 37) % 900;
            let data: Vec<u8> = (0..len)
                .map(|_| {
                    seed = seed
                        .wrapping_mul(6_364_136_223_846_793_005)
                        .wrapping_add(1_442_695_040_888_963_407);
                    (seed >> 56) as u8
                })
                .collect();
            let header = MessageHeader {
                channel_id: ch,
                sequence: sent,
                log_time: u64::from(sent),
                publish_time: u64::from(sent),
            };
            w.write_to_known_channel(&header, &data).unwrap();
            sent += 1;
        }
        checkpoint(&mut w, &end).unwrap();
        counts.push(u64::from(sent));
    }
    w.finish().unwrap();
    let mut file = w.into_inner();
    file.complete().unwrap();

    let writes = &file.store().0;
    let (mut last, mut states) = (0, 0);
    let image = replay(writes, |i, image, piece| {
        let (n, _) =
            readable(image).unwrap_or_else(|e| panic!("killed in write {i}: not valid: {e}"));
        assert!(counts.contains(&n) && n >= last, "write {i}: {n} messages");
        last = n;
        states += usize::from(piece);
    });
    let pieces_over_one = writes
        .iter()
        .filter_map(|(at, op)| op.as_ref().map(|b| (*at as usize, *at as usize + b.len())))
        .filter(|&(start, stop)| start / 4096 != (stop - 1) / 4096)
        .count();
    assert_eq!(readable(&image), Ok((u64::from(sent), true)));
    assert!(
        states > 300 && pieces_over_one > 50,
        "{states} states, {pieces_over_one} split writes"
    );
    // Some checkpoint needed padding to keep its footer in one page, and the finished file
    // keeps every checkpoint record whole.
    let records: Vec<_> = mcap::read::LinearReader::new(&image)
        .unwrap()
        .map(Result::unwrap)
        .filter_map(|r| match r {
            mcap::records::Record::Unknown { opcode, data } if opcode == CHECKPOINT_OP => {
                Some(data.len())
            }
            _ => None,
        })
        .collect();
    assert_eq!(records.len(), counts.len());
    assert!(
        records
            .iter()
            .all(|&l| (TRAILER_LEN..TRAILER_LEN + END_LEN).contains(&l))
    );
    assert!(records.iter().any(|&l| l > TRAILER_LEN));
}

/// Issue 25 (minor): `workspace.mcap.partial` stayed 0 bytes while the cloud was packed and
/// written, so a kill in that window left a file the reader rejects. Replayed write by write
/// and page by page as in the test above: from the end of the first write on, every state of
/// the cloud's log reads as a valid MCAP; the mechanism (`/tf`, `/scene`) is on disk before
/// the cloud is, and the finished file holds the cloud with its summary.
#[test]
fn a_kill_while_the_cloud_is_written_leaves_a_valid_file() {
    let model = hd2_core::device::DeviceModel::hd2().unwrap();
    let points: Vec<[f64; 6]> = (0..20_000)
        .map(|i| {
            let x = f64::from(i);
            [x.sin(), x.cos(), 1e-3 * x, 1.0 + x, 0.5, 0.0]
        })
        .collect();
    let file = write_point_cloud_to(
        DurableFile::new(Recorder::default()),
        "cloud",
        &model,
        &points,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let (mut states, mut seen) = (0, std::collections::BTreeSet::new());
    let image = replay(&file.store().0, |i, image, _| {
        let (n, _) =
            readable(image).unwrap_or_else(|e| panic!("killed in write {i}: not valid: {e}"));
        seen.insert(n);
        states += 1;
    });
    // The finished file: the device's description, /tf, /scene and the cloud, with the
    // summary; before it, the empty log and then everything but the cloud (while the cloud was
    // written) were what a kill left.
    let (all, summary) = readable(&image).unwrap();
    assert!(summary);
    assert_eq!(
        seen.into_iter().collect::<Vec<_>>(),
        [0, all - 1, all],
        "{states} states"
    );
    assert!(states > 10, "{states} states");
}

/// Issue 25 (minor): the trail held every handle point (24 B a step). Bounded now: at most
/// twice its drawing size whatever the run's length, evenly spaced over the whole path, the
/// first and the last point drawn.
#[test]
fn the_trail_is_bounded_and_spans_the_whole_path() {
    for n in [1usize, 7, 999, 1000, 2001, 10_000, 1_000_003] {
        let mut t = Trail::new(1000);
        for i in 0..n {
            t.push(Vector3::new(i as f64, 0.0, 0.0));
        }
        assert_eq!(t.len(), n);
        assert!(
            t.kept.len() <= 2000 && t.kept.capacity() <= 2000,
            "{n}: {}",
            t.kept.len()
        );
        let p = t.points();
        assert!(
            p.len() <= 1001 && p.len() >= n.min(500),
            "{n}: {} points",
            p.len()
        );
        assert_eq!(p[0].x, 0.0);
        assert_eq!(p.last().unwrap().x, (n - 1) as f64);
        // Even spacing: every gap but the last two (to the last kept and the newest point) is
        // the same, and those are no longer.
        let gaps: Vec<f64> = p.windows(2).map(|w| w[1].x - w[0].x).collect();
        if gaps.len() > 3 {
            let (g, k) = (gaps[0], gaps.len() - 2);
            assert!(gaps[..k].iter().all(|&x| x == g), "{n}: {gaps:?}");
            assert!(gaps[k..].iter().all(|&x| x <= g), "{n}");
        }
    }
}

/// Issue 24 item 5: the handle is drawn around the arms' last links (it was inside their
/// half-handle cylinders, never visible with the loop closed), on every gallery device.
#[test]
fn the_handle_encloses_the_links() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/");
    let mut devices = vec![DeviceModel::hd2().unwrap()];
    for f in ["five_bar.toml", "delta.toml", "gough_stewart.toml"] {
        devices.push(
            crate::device::device_from_toml_file(std::path::Path::new(&format!("{dir}{f}")))
                .unwrap(),
        );
    }
    for dev in &devices {
        let s = super::scenery::scene(dev, &[], 0);
        let handle = s.entities.iter().find(|e| e.id == "handle").unwrap();
        let width = |c: &CylinderPrimitive| c.size.as_ref().map_or(0.0, |v| v.x.max(v.y));
        let h = width(&handle.cylinders[0]);
        let widest = s
            .entities
            .iter()
            .filter(|e| e.id != "handle")
            .flat_map(|e| e.cylinders.iter())
            .map(width)
            .fold(0.0, f64::max);
        assert!(
            h > 1.2 * widest,
            "{}: handle {h} vs links {widest}",
            dev.name()
        );
    }
}

/// Issue 24 item 5: `/handle/desired` takes the trajectory's axis (its z on the axis), and
/// stays the identity for a trajectory without axes.
#[test]
fn the_desired_pose_has_the_trajectorys_axis() {
    let axes = vec![Vector3::z(), Vector3::x()];
    let traj = hd2_core::track::Trajectory::from_samples(
        vec![0.0, 1.0],
        vec![Vector3::zeros(); 2],
        Some(axes),
    )
    .unwrap();
    for t in [0.0, 0.3, 1.0] {
        let r = desired_orientation(Some(&traj), t);
        let z = r.rotation().rotate(&Vector3::z());
        assert!(
            (z - traj.desired_axis(t).unwrap()).amax() < 1e-15,
            "t = {t}"
        );
    }
    let r = desired_orientation(Some(&traj), 1.0);
    assert!((r.rotation().rotate(&Vector3::z()) - Vector3::x()).amax() < 1e-15);
    let paper = hd2_core::track::Trajectory::paper(Vector3::zeros());
    assert_eq!(desired_orientation(Some(&paper), 0.5), Se3::identity());
    assert_eq!(desired_orientation(None, 0.5), Se3::identity());
}
