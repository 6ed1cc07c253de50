//! The Rokoko live-stream receiver on 127.0.0.1, fed by packets the test sends: JSON v3 and
//! v2, LZ4-compressed, garbage, oversize; and a flood.

use dexforge_retarget::glove::{self, Side};
use dexforge_retarget::keypoints::Frame;
use dexforge_retarget::live::{self, Fault, RokokoReceiver};
use std::io::Write;
use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// A flat right hand 10 cm long, its wrist at `x` along the room's x axis.
fn hand(x: f64) -> Frame {
    let mut f = [[x, 0.0, 0.0]; 21];
    for finger in 0..5 {
        for joint in 0..4 {
            f[1 + 4 * finger + joint] = [
                x - 0.04 + 0.02 * finger as f64,
                0.09 + 0.03 * joint as f64,
                0.01,
            ];
        }
    }
    f
}

fn lz4(bytes: &[u8]) -> Vec<u8> {
    let mut e = lz4_flex::frame::FrameEncoder::new(Vec::new());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

fn packet(x: f64, version: u8) -> Vec<u8> {
    glove::rokoko_packet(&hand(x), Side::Right, version, 0.0)
        .to_string()
        .into_bytes()
}

/// Polls until `want` datagrams have been read (frames and errors together).
fn read_all(rx: &mut RokokoReceiver, want: usize) {
    for _ in 0..200 {
        if rx.packets() >= want {
            return;
        }
        rx.poll(Duration::from_millis(50));
    }
    panic!("{} of {want} packets arrived", rx.packets());
}

#[test]
fn v3_v2_and_lz4_packets_decode_like_a_recording_and_bad_ones_are_counted_by_kind() {
    let mut rx = RokokoReceiver::bind("127.0.0.1:0", Side::Right, 16).unwrap();
    let addr = rx.local_addr().unwrap();
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    // A packet whose JSON inflates far past the cap (a long run of spaces compresses to
    // almost nothing).
    let mut huge = packet(0.0, 3);
    huge.extend(std::iter::repeat_n(b' ', 2 * live::MAX_DECOMPRESSED));
    let huge = lz4(&huge);
    assert!(huge.len() < 60_000, "the oversize packet fits a datagram");
    let mut truncated = lz4(&packet(0.0, 3));
    truncated.truncate(truncated.len() / 2);
    let sends: Vec<Vec<u8>> = vec![
        packet(0.25, 3),
        packet(0.5, 2),
        lz4(&packet(0.75, 3)),
        b"not json".to_vec(),
        huge,
        truncated,
        br#"{"version": 3, "scene": {"actors": []}}"#.to_vec(),
    ];
    for s in &sends {
        tx.send_to(s, addr).unwrap();
    }
    read_all(&mut rx, sends.len());
    // The frames are what a recording of the same packets reads as.
    let dir = std::env::temp_dir().join(format!("dexforge-live-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("same.json");
    let packets: Vec<serde_json::Value> = [(0.25, 3), (0.5, 2), (0.75, 3)]
        .iter()
        .map(|&(x, v)| glove::rokoko_packet(&hand(x), Side::Right, v, 0.0))
        .collect();
    std::fs::write(&file, serde_json::to_string(&packets).unwrap()).unwrap();
    let recorded = glove::read_rokoko(&file, Side::Right, None).unwrap();
    assert_eq!(rx.drain(), recorded);
    let e = rx.errors();
    let counts: Vec<(Fault, usize)> = e.counts().into_iter().filter(|c| c.1 > 0).collect();
    assert_eq!(
        counts,
        [
            (Fault::Lz4, 1),
            (Fault::TooLarge, 1),
            (Fault::Json, 1),
            (Fault::Frame, 1)
        ]
    );
    let last: Vec<&str> = e.last().collect();
    assert!(last[0].starts_with("packet 4 from 127.0.0.1:"), "{last:?}");
    assert!(
        last[1].contains("decompresses past 1048576 bytes"),
        "{last:?}"
    );
    assert!(last[3].contains("no actors"), "{last:?}");
    assert!(e.summary().contains("1 too large"), "{}", e.summary());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_error_record_and_the_queue_stay_bounded() {
    let mut rx = RokokoReceiver::bind("127.0.0.1:0", Side::Right, 4).unwrap();
    let addr = rx.local_addr().unwrap();
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let junk = vec![b'x'; 1000];
    for i in 0..300 {
        tx.send_to(&junk, addr).unwrap();
        if i % 50 == 0 {
            // The socket's buffer holds a few hundred KB: read as it goes.
            rx.poll(Duration::from_millis(20));
        }
    }
    read_all(&mut rx, 300);
    assert_eq!(rx.errors().count(Fault::Json), 300);
    assert_eq!(rx.errors().last().count(), live::KEPT_MESSAGES);
    assert!(rx.errors().last().all(|m| m.len() < 300));
    // Ten frames into a queue of four keep the newest four.
    for i in 0..10 {
        tx.send_to(&packet(i as f64 * 0.01, 3), addr).unwrap();
    }
    read_all(&mut rx, 310);
    assert_eq!(rx.dropped(), 6);
    assert!((rx.latest().unwrap()[0][0] - 0.09).abs() < 1e-12);
}

#[test]
fn poll_returns_under_a_flood_that_never_pauses() {
    let mut rx = RokokoReceiver::bind("127.0.0.1:0", Side::Right, 8).unwrap();
    let addr = rx.local_addr().unwrap();
    let stop = AtomicBool::new(false);
    let flooding = AtomicBool::new(true);
    std::thread::scope(|s| {
        s.spawn(|| {
            let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
            let p = packet(0.1, 3);
            // Sends without a pause until the receiver's poll has returned (or, were it never
            // to return, for a minute).
            let since = std::time::Instant::now();
            while !stop.load(Ordering::Relaxed) && since.elapsed() < Duration::from_secs(60) {
                let _ = tx.send_to(&p, addr);
            }
            flooding.store(false, Ordering::Relaxed);
        });
        // Wait for the flood to reach the socket.
        while rx.packets() == 0 {
            rx.poll(Duration::from_millis(10));
        }
        let got = rx.poll(Duration::from_millis(100));
        let still_flooding = flooding.load(Ordering::Relaxed);
        stop.store(true, Ordering::Relaxed);
        assert!(still_flooding, "poll returned only when the flood stopped");
        assert!(got > 0);
        assert!(rx.drain().len() <= 8);
    });
}

#[test]
fn a_zero_budget_reads_nothing_and_an_idle_socket_gives_nothing() {
    let mut rx = RokokoReceiver::bind("127.0.0.1:0", Side::Right, 8).unwrap();
    assert_eq!(rx.poll(Duration::from_millis(20)), 0);
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    tx.send_to(&packet(0.0, 3), rx.local_addr().unwrap())
        .unwrap();
    assert_eq!(rx.poll(Duration::ZERO), 0);
    read_all(&mut rx, 1);
    assert!(rx.next_frame().is_some());
}
