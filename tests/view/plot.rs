//! Integration tests for `rpp_control::plot::write_panels`.
//!
//! The `image` crate is only a transitive dependency (via plotters-bitmap), so the PNG is
//! validated structurally here: signature, IHDR size/colour type, every chunk's CRC-32, at
//! least one IDAT chunk and a final IEND.

use std::path::Path;

use crate::common::tmpdir;
use rpp_control::plot::{write_panels, Panel, PlotError, Series};

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];

fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

fn be_u32(b: &[u8]) -> u32 {
    u32::from_be_bytes([b[0], b[1], b[2], b[3]])
}

/// Check the PNG structure and return (width, height).
fn check_png(bytes: &[u8]) -> (u32, u32) {
    assert!(bytes.len() > 33, "PNG too short: {} bytes", bytes.len());
    assert_eq!(bytes[..8], PNG_SIGNATURE, "PNG signature");
    let mut pos = 8;
    let mut chunks = Vec::new();
    let mut size = None;
    while pos < bytes.len() {
        assert!(pos + 12 <= bytes.len(), "truncated chunk header at {pos}");
        let len = be_u32(&bytes[pos..]) as usize;
        let kind = &bytes[pos + 4..pos + 8];
        let end = pos + 8 + len;
        assert!(
            end + 4 <= bytes.len(),
            "truncated chunk {:?}",
            String::from_utf8_lossy(kind)
        );
        let stored_crc = be_u32(&bytes[end..]);
        assert_eq!(
            crc32(&bytes[pos + 4..end]),
            stored_crc,
            "CRC of chunk {:?}",
            String::from_utf8_lossy(kind)
        );
        if kind == b"IHDR" {
            assert!(chunks.is_empty(), "IHDR must be the first chunk");
            assert_eq!(len, 13);
            let d = &bytes[pos + 8..end];
            size = Some((be_u32(d), be_u32(&d[4..])));
            assert_eq!(d[8], 8, "bit depth");
            assert!(matches!(d[9], 2 | 6), "RGB or RGBA colour type, got {}", d[9]);
        }
        chunks.push(String::from_utf8_lossy(kind).into_owned());
        pos = end + 4;
    }
    assert_eq!(chunks.first().map(String::as_str), Some("IHDR"));
    assert_eq!(chunks.last().map(String::as_str), Some("IEND"));
    assert!(chunks.iter().any(|c| c == "IDAT"), "no image data: {chunks:?}");
    size.expect("IHDR")
}

fn series(label: &str, x: Vec<f64>, y: Vec<f64>, dashed: bool) -> Series {
    Series {
        label: label.to_owned(),
        x,
        y,
        dashed,
    }
}

fn sample_panels(n: usize) -> Vec<Panel> {
    let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.002).collect();
    let q_ref: Vec<f64> = t.iter().map(|&t| (t * 1.5).sin()).collect();
    let q: Vec<f64> = t
        .iter()
        .map(|&t| (t * 1.5).sin() * (1.0 - (-4.0 * t).exp()) + 0.02 * (40.0 * t).sin())
        .collect();
    let e: Vec<f64> = q_ref.iter().zip(&q).map(|(r, q)| r - q).collect();
    let cost: Vec<f64> = (0..60).map(|k| 10.0 * (-0.12 * k as f64).exp() + 1e-3).collect();
    let iters: Vec<f64> = (0..60).map(f64::from).collect();
    vec![
        Panel {
            title: "Joint 1 tracking".into(),
            x_label: "time [s]".into(),
            y_label: "θ₁ [rad]".into(),
            series: vec![
                series("reference", t.clone(), q_ref, true),
                series("measured", t.clone(), q, false),
            ],
            log_y: false,
        },
        Panel {
            title: "Tracking error".into(),
            x_label: "time [s]".into(),
            y_label: "e₁ [rad]".into(),
            series: vec![series("e₁", t, e, false)],
            log_y: false,
        },
        Panel {
            title: "PSO convergence".into(),
            x_label: "iteration".into(),
            y_label: "best cost".into(),
            series: vec![series("global best", iters, cost, false)],
            log_y: true,
        },
    ]
}

#[test]
fn three_panel_png_has_expected_size_and_structure() {
    let dir = tmpdir("plot_three");
    let path = dir.path().join("three.png");
    write_panels(&path, "RPP arm — test figure", &sample_panels(5000), 900, 300).expect("write_panels");

    let bytes = std::fs::read(&path).expect("read png");
    // A 900x(44+3*300) RGB image with text and lines: well above a blank-image size, far
    // below the raw size (900*944*3 = 2.5 MB).
    assert!(
        (5_000..2_500_000).contains(&bytes.len()),
        "implausible PNG size {}",
        bytes.len()
    );
    let (w, h) = check_png(&bytes);
    assert_eq!((w, h), (900, 44 + 3 * 300));

    // No temporary files are left next to the output.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("three.png")]);
}

#[test]
fn empty_title_has_no_title_strip() {
    let dir = tmpdir("plot_notitle");
    let path = dir.path().join("one.png");
    write_panels(&path, "", &sample_panels(100)[..1], 400, 200).expect("write_panels");
    let (w, h) = check_png(&std::fs::read(&path).unwrap());
    assert_eq!((w, h), (400, 200));
}

#[test]
fn degenerate_data_still_renders() {
    let dir = tmpdir("plot_degenerate");
    let path = dir.path().join("degenerate.png");
    let nan = f64::NAN;
    let inf = f64::INFINITY;
    let panels = vec![
        Panel {
            title: "empty and NaN-only".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![
                series("empty", vec![], vec![], false),
                series("nan", vec![0.0, 1.0, 2.0], vec![nan, nan, nan], true),
                series("", vec![inf, -inf], vec![1.0, 2.0], false),
            ],
            log_y: false,
        },
        Panel {
            title: "constant".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![
                series("const", vec![3.0; 4], vec![7.0; 4], false),
                series("single", vec![1.0], vec![0.0], false),
            ],
            log_y: false,
        },
        Panel {
            title: "log with non-positive values".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![
                series("mixed", vec![0.0, 1.0, 2.0, 3.0], vec![-1.0, 0.0, 5.0, nan], false),
                series("all negative", vec![0.0, 1.0], vec![-1.0, -2.0], true),
            ],
            log_y: true,
        },
        Panel {
            title: "no series at all".into(),
            x_label: String::new(),
            y_label: String::new(),
            series: vec![],
            log_y: true,
        },
    ];
    write_panels(&path, "degenerate", &panels, 600, 200).expect("degenerate data must render");
    let (w, h) = check_png(&std::fs::read(&path).unwrap());
    assert_eq!((w, h), (600, 44 + 4 * 200));
}

#[test]
fn missing_directory_is_an_error_naming_the_path() {
    let dir = tmpdir("plot_missing");
    let path = dir.path().join("does_not_exist").join("fig.png");
    let err = write_panels(&path, "t", &sample_panels(50), 500, 200).unwrap_err();
    assert!(matches!(err, PlotError::Write { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(msg.contains(&path.display().to_string()), "{msg}");
    assert!(!path.exists());
}

#[test]
fn bad_arguments_are_errors_not_panics() {
    let dir = tmpdir("plot_badargs");
    let path = dir.path().join("bad.png");

    let err = write_panels(&path, "t", &[], 500, 200).unwrap_err();
    assert!(matches!(err, PlotError::PanelCount { count: 0, .. }), "{err:?}");
    assert!(err.to_string().contains(&path.display().to_string()));

    let five = [sample_panels(10), sample_panels(10)].concat();
    let err = write_panels(&path, "t", &five[..5], 500, 200).unwrap_err();
    assert!(matches!(err, PlotError::PanelCount { count: 5, .. }), "{err:?}");

    let err = write_panels(&path, "t", &sample_panels(10), 0, 200).unwrap_err();
    assert!(matches!(err, PlotError::Size { .. }), "{err:?}");
    let err = write_panels(&path, "t", &sample_panels(10), 500, u32::MAX).unwrap_err();
    assert!(matches!(err, PlotError::Size { .. }), "{err:?}");

    let mut p = sample_panels(10);
    p[1].series[0].y.pop();
    let err = write_panels(&path, "t", &p, 500, 200).unwrap_err();
    assert!(
        matches!(
            err,
            PlotError::SeriesLength {
                panel: 1,
                series: 0,
                x_len: 10,
                y_len: 9,
                ..
            }
        ),
        "{err:?}"
    );
    assert!(err.to_string().contains(&path.display().to_string()));
    assert!(!path.exists());
}

#[test]
fn overwrites_existing_file_and_is_thread_safe() {
    let dir = tmpdir("plot_threads");
    let handles: Vec<_> = (0..4)
        .map(|i| {
            let path = dir.path().join(format!("t{i}.png"));
            std::thread::spawn(move || {
                for _ in 0..2 {
                    write_panels(&path, "thread", &sample_panels(200)[..2], 400, 150).unwrap();
                }
                check_png(&std::fs::read(&path).unwrap())
            })
        })
        .collect();
    for h in handles {
        assert_eq!(h.join().unwrap(), (400, 44 + 2 * 150));
    }
}

/// Render the sample figure to `/tmp/plot_sample.png` for visual inspection:
/// `cargo test --test view plot::render_sample -- --ignored`.
#[test]
#[ignore]
fn render_sample() {
    let path = Path::new("/tmp/plot_sample.png");
    write_panels(path, "RPP arm — sample report figure", &sample_panels(5000), 1000, 300).unwrap();
    let degenerate = Path::new("/tmp/plot_sample_degenerate.png");
    let nan = f64::NAN;
    let panels = vec![
        Panel {
            title: "gaps, constant, empty".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![
                series(
                    "gappy",
                    vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
                    vec![0.0, 1.0, nan, 2.0, nan, 1.0, 0.5],
                    false,
                ),
                series("const", vec![0.0, 6.0], vec![1.0, 1.0], true),
                series("empty", vec![], vec![], false),
            ],
            log_y: false,
        },
        Panel {
            title: "constant only".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![series("seven", vec![3.0; 4], vec![7.0; 4], false)],
            log_y: false,
        },
        Panel {
            title: "log, one decade".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![series("y", vec![0.0, 1.0, 2.0, 3.0], vec![-1.0, 2.0, 5.0, 3.0], false)],
            log_y: true,
        },
    ];
    write_panels(degenerate, "degenerate sample", &panels, 800, 220).unwrap();
}
